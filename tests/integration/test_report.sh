#!/usr/bin/env bash
# epc report end to end: build the small database, report on its held-out set (and a
# comparison of two strategies), recount the JSON's figures from the per-tick logs with an
# independent reader, and render report.html in headless Chromium to a screenshot.
#   test_report.sh EPC SOURCE_DIR WORK_DIR
set -u
epc="$1"
src="$2"
work="$3"
rm -rf "$work" && mkdir -p "$work"
export SOURCE_DATE_EPOCH=1700000000
. "$(dirname "${BASH_SOURCE[0]}")/cli_helpers.sh"

"$epc" build "$src/datasets/configs/ci_small.yaml" -o "$work/db.h5" -q --threads 2 ||
  fail "epc build"
# The project's own CI gate: the artifact it just built validates against its config.
"$epc" validate "$work/db.h5" --config "$src/datasets/configs/ci_small.yaml" > "$work/validate.out" 2>&1 ||
  { cat "$work/validate.out"; fail "epc validate on the freshly built database"; }
echo "PASS epc validate"
"$epc" report "$work/db.h5" --eval "$src/datasets/evaluation/ci_small.yaml" -o "$work/report" \
  --compare-strategy scan > "$work/report.out" 2>&1 || { cat "$work/report.out"; fail "epc report"; }
for f in report.json report.html fig_controllers.png fig_miss_map.png fig_tracking.png; do
  [ -s "$work/report/$f" ] || fail "missing $f"
done
echo "PASS report written"

# The JSON against counts recomputed from the tick logs (a separate reader, not the C++).
/usr/bin/python3 - "$work/report" <<'PY' || fail "JSON figures differ from the recount"
import csv, json, math, os, sys
d = sys.argv[1]
r = json.load(open(os.path.join(d, "report.json")))
s = r["summary"]
for key in ["coverage", "queries", "fallback_calls", "controllers", "constraint_violations"]:
    assert key in s, key
assert s["candidates_checked"]["mean"] >= 1 and s["query_latency_us"]["p99"] > 0
tot = {"q": 0, "hit": 0, "fb": 0, "viol": 0, "ae": [0.0, 0.0, 0.0]}
for t in r["trajectories"]:
    rows = list(csv.DictReader(open(os.path.join(d, t["ticks_file"]))))
    q = len(rows)
    hit = sum(1 for x in rows if x["status"] == "0")
    fb = sum(1 for x in rows if x["status"] == "1")
    viol = sum(1 for x in rows if float(x["violation"]) > 1e-6)
    ae = [sum(abs(float(x["p" + a]) - float(x["r" + a])) for x in rows) for a in "xyz"]
    assert t["queries"] == q, (t["name"], t["queries"], q)
    assert t["hits"] == hit and t["fallback_calls"] == fb and t["constraint_violations"] == viol
    assert abs(t["coverage"] - hit / q) < 1e-12
    for i, a in enumerate("xyz"):
        assert math.isclose(t["tracking_mae_m"][a], ae[i] / q, rel_tol=1e-6, abs_tol=1e-9)
    cand = [int(x["candidates"]) for x in rows]
    assert math.isclose(t["candidates_checked"]["mean"], sum(cand) / q, rel_tol=1e-12)
    tot["q"] += q; tot["hit"] += hit; tot["fb"] += fb; tot["viol"] += viol
    tot["ae"] = [tot["ae"][i] + ae[i] for i in range(3)]
assert s["queries"] == tot["q"] and s["hits"] == tot["hit"] and s["fallback_calls"] == tot["fb"]
assert abs(s["coverage"] - tot["hit"] / tot["q"]) < 1e-12
assert s["constraint_violations"] == tot["viol"]
for i, a in enumerate("xyz"):
    assert math.isclose(s["tracking_mae_m"][a], tot["ae"][i] / tot["q"], rel_tol=1e-6)
assert len(r["runs"]) == 2 and r["runs"][1]["strategy"] == "scan"
# The strategies give the same commands, hence the same flights and coverage.
assert r["runs"][1]["summary"]["hits"] == s["hits"], "scan and Markov disagree"
assert r["runs"][1]["summary"]["candidates_checked"]["mean"] >= s["candidates_checked"]["mean"]
print("PASS JSON matches the recount:", tot["q"], "queries,", tot["hit"], "hits")
PY

# Two databases side by side: the small database against a shard of its own build.
"$epc" build "$src/datasets/configs/ci_small.yaml" -o "$work/half.h5" -q --no-evaluation \
  --shard 0/2 || fail "shard build"
"$epc" report "$work/db.h5" --eval "$src/datasets/evaluation/ci_small.yaml" -o "$work/cmp" \
  --compare "$work/half.h5" --no-figures > /dev/null || fail "report --compare"
/usr/bin/python3 - "$work/cmp/report.json" <<'PY' || fail "comparison JSON"
import json, sys
r = json.load(open(sys.argv[1]))
a, b = r["runs"]
assert a["artifact"].endswith("db.h5") and b["artifact"].endswith("half.h5"), (a["artifact"], b["artifact"])
assert a["summary"]["queries"] == b["summary"]["queries"]
assert all("controllers" in t for t in a["trajectories"])
print("PASS comparison of two databases: coverage", a["summary"]["coverage"], "vs", b["summary"]["coverage"])
PY

# One CSV and a folder of CSVs are evaluation sets too.
"$epc" report "$work/db.h5" --eval "$src/datasets/trajectories/synthetic_flight_20hz.csv" \
  -o "$work/one" --no-figures -q > /dev/null 2>&1 || "$epc" report "$work/db.h5" \
  --eval "$src/datasets/trajectories/synthetic_flight_20hz.csv" -o "$work/one" --no-figures \
  > /dev/null || fail "report on one CSV"
[ -s "$work/one/report.json" ] || fail "no report.json for one CSV"
"$epc" report "$work/db.h5" --eval "$src/datasets/trajectories" -o "$work/folder" --no-figures \
  > /dev/null || fail "report on a folder"
echo "PASS CSV and folder evaluation sets"

# Bad input: a CSV with a text cell names the line and column; exit 2.
printf 't,px,py,pz\n0,0,0,1\n0.1,abc,0,1\n' > "$work/bad.csv"
"$epc" report "$work/db.h5" --eval "$work/bad.csv" -o "$work/bad" > "$work/bad.out" 2>&1
rc=$?
[ $rc -eq 2 ] || fail "bad CSV: exit $rc, expected 2"
grep -q "bad.csv" "$work/bad.out" && grep -q "3" "$work/bad.out" || fail "bad CSV message: $(cat "$work/bad.out")"
echo "PASS bad CSV rejected"

# The page renders in headless Chromium without console errors.
chromium_bin="$(command -v chromium || true)"
if [ -z "$chromium_bin" ]; then fail "chromium not installed (scripts/setup.sh installs it)"; fi
"$chromium_bin" --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --window-size=1200,2400 --enable-logging=stderr --v=0 \
  --screenshot="$work/report/screenshot.png" "file://$work/report/report.html" \
  > "$work/chromium.log" 2>&1 || { cat "$work/chromium.log"; fail "chromium"; }
[ -s "$work/report/screenshot.png" ] || fail "no screenshot"
if grep -E "CONSOLE|Uncaught|Failed to load resource" "$work/chromium.log"; then
  fail "console errors in the page"
fi
echo "PASS report.html rendered: $work/report/screenshot.png"
