#!/usr/bin/env bash
# epc report end to end, in one of three modes (each its own CTest entry, a few seconds in
# Release and a few minutes under the sanitizers):
#   outer       (default) build the small database, report on its held-out set (and a comparison
#               of two strategies), recount the JSON's figures and its miss explanations from the
#               per-tick logs with an independent reader, and render report.html in headless
#               Chromium to a screenshot;
#   full_state  the same for the small full-state build;
#   cascaded    the small cascaded build, flown outer over inner: both databases' coverage
#               against the build's evaluation, and the choice of databases by --name.
# In every mode the report's coverage must equal the one `epc build` printed for its evaluation:
# the same evaluation set, seed, plant and query.
#   test_report.sh EPC SOURCE_DIR WORK_DIR [MODE]
set -u
epc="$1"
src="$2"
mode="${4:-outer}"
# The modes run in parallel under ctest -j: each its own folder, none inside another's.
work="$3"
[ "$mode" = outer ] || work="$3.$mode"
rm -rf "$work" && mkdir -p "$work"
export SOURCE_DATE_EPOCH=1700000000
. "$(dirname "${BASH_SOURCE[0]}")/cli_helpers.sh"

# check_misses DIR: report.json's `misses` against a recount from the tick logs.
check_misses() {
  /usr/bin/python3 - "$1" <<'PY' || fail "miss explanations differ from the recount"
import csv, json, math, os, sys
d = sys.argv[1]
r = json.load(open(os.path.join(d, "report.json")))
m = r["misses"]
assert m == r["runs"][0]["misses"], "top-level misses differ from runs[0]"
logs = [list(csv.DictReader(open(os.path.join(d, t["ticks_file"])))) for t in r["trajectories"]]
blocks = len(m["by_block"])
miss_ticks = sum(1 for rows in logs for x in rows if x["status"] != "0")
assert m["ticks"] == miss_ticks, (m["ticks"], miss_ticks)
assert m["fallback"] == sum(1 for rows in logs for x in rows if x["status"] == "1")
# A block missed on a tick that was queried (not rejected) and whose controller is -1.
per_block = [sum(1 for rows in logs for x in rows if x["status"] in ("1", "2")
                 and x[f"controller_{b}"] == "-1") for b in range(blocks)]
assert [b["misses"] for b in m["by_block"]] == per_block, (m["by_block"], per_block)
assert len(m["records"]) == miss_ticks, (len(m["records"]), miss_ticks)
def nan(v):
    return v is None or (isinstance(v, float) and math.isnan(v))
primary = {}
for rec in m["records"]:
    x = logs[rec["trajectory"]][rec["tick"]]
    assert x["status"] == str(rec["status"]) and x["status"] != "0"
    assert math.isclose(float(x["t"]), rec["t"], abs_tol=1e-9)
    e = math.sqrt(sum((float(x["p" + a]) - float(x["r" + a])) ** 2 for a in "xyz"))
    # The logs keep 9 significant digits of positions of a few metres.
    assert math.isclose(e, rec["position_error_m"], rel_tol=1e-6, abs_tol=1e-7), (e, rec)
    vr = float(x["velocity_ratio"])
    if rec["velocity"] is None:
        assert math.isnan(vr)
    else:
        assert math.isclose(vr, rec["velocity"]["ratio"], rel_tol=1e-6, abs_tol=1e-9)
        v = float(x["v" + "xyz"[rec["velocity"]["axis"]]])
        assert math.isclose(v / rec["velocity"]["bound"], vr, rel_tol=1e-6, abs_tol=1e-8)
    assert math.isclose(float(x["a_ref"]), rec["reference_acceleration_m_s2"], rel_tol=1e-6,
                        abs_tol=1e-9)
    missed = [b for b in range(blocks) if x[f"controller_{b}"] == "-1"] if x["status"] != "3" else []
    assert [b["block"] for b in rec["blocks"]] == missed, (rec, missed)
    for b in rec["blocks"]:
        # The nearest stored controller did not answer: some condition fails, by the amount of
        # its largest failed row, listed largest first.
        assert b["worst_violation"] is not None and b["worst_violation"] > 0, b
        rows = b["violated_rows"]
        assert rows and b["violated_rows_total"] >= len(rows), b
        assert math.isclose(rows[0]["amount"], b["worst_violation"], rel_tol=1e-12), b
        assert all(p["amount"] >= q["amount"] for p, q in zip(rows, rows[1:])), b
        for v in rows:
            assert v["condition"] in ("primal", "dual"), v
            # "vx <= 1.65 at x_5" is of kind "vx upper", at step 5.
            assert v["name"].split()[0] == v["kind"].split()[0], v
            assert v["name"].endswith("_" + str(v["step"])), v
            assert (v["condition"] == "dual") == (v["row"] in b["active_rows"]), (v, b["active_rows"])
        key = (rows[0]["kind"], rows[0]["condition"])
        primary[key] = primary.get(key, 0) + 1
got = {(k["kind"], k["condition"]): k["primary"] for k in m["by_row_kind"] if k["primary"]}
assert got == primary, (got, primary)
# The quantiles at misses are those of the recounted position errors (linear interpolation).
errs = sorted(math.sqrt(sum((float(x["p" + a]) - float(x["r" + a])) ** 2 for a in "xyz"))
              for rows in logs for x in rows if x["status"] != "0")
q = m["at_misses"]["position_error_m"]
assert q["count"] == len(errs)
if errs:
    pos = 0.5 * (len(errs) - 1)
    i = int(math.floor(pos)); j = min(i + 1, len(errs) - 1)
    med = errs[i] + (pos - i) * (errs[j] - errs[i])
    assert math.isclose(q["median"], med, rel_tol=1e-6, abs_tol=1e-7), (q, med)
    assert math.isclose(q["max"], errs[-1], rel_tol=1e-6, abs_tol=1e-7)
hits = sum(1 for rows in logs for x in rows if x["status"] == "0")
assert m["at_hits"]["position_error_m"]["count"] == hits
print("PASS misses match the recount:", miss_ticks, "ticks,", per_block, "per block; top kinds",
      sorted(got.items(), key=lambda kv: -kv[1])[:3])
PY
}

# check_build_coverage BUILD_OUT REPORT_JSON: the report's hits and queries are the build's.
check_build_coverage() {
  /usr/bin/python3 - "$1" "$2" <<'PY' || fail "report coverage differs from the build's evaluation"
import json, re, sys
out = open(sys.argv[1]).read()
r = json.load(open(sys.argv[2]))
hit, q = map(int, re.search(r"(\d+) of (\d+) queries from the database", out).groups())
s = r["summary"]
assert (s["hits"], s["queries"]) == (hit, q), ((s["hits"], s["queries"]), (hit, q))
# The build's coverage against size travels in the artifact: its first point is the database
# as built, flown over the same set, so it is the evaluation's coverage; the rest shrink.
curve = r["runs"][0]["build_size"]["curve"]
assert len(curve) >= 2, curve
assert abs(curve[0]["coverage"] - hit / q) < 1e-12, (curve[0], hit, q)
assert all(b["bytes"] < a["bytes"] and b["controllers"] < a["controllers"]
           for a, b in zip(curve, curve[1:])), curve
inner = re.search(r"inner coverage .*\((\d+) of (\d+) inner queries from the database, (\d+) fallback", out)
if inner:
    ih, iq, ifb = map(int, inner.groups())
    i = r["inner_loop"]
    assert i is not None, "a cascaded build's report has no inner_loop"
    # Independent of the build: the inner loop runs at twice the outer rate (200 / 100 Hz), one
    # query per inner tick, each a hit, a fallback or a rejection.
    assert i["queries"] == 2 * s["queries"], (i["queries"], s["queries"])
    assert i["hits"] + i["fallback_calls"] + i["rejected_inputs"] == i["queries"], i
    assert (i["hits"], i["queries"], i["fallback_calls"]) == (ih, iq, ifb), (i, (ih, iq, ifb))
else:
    assert r["inner_loop"] is None
print("PASS report coverage equals the build's:", hit, "of", q,
      "" if not inner else f"; inner {r['inner_loop']['hits']} of {r['inner_loop']['queries']}")
PY
}

if [ "$mode" = full_state ] || [ "$mode" = cascaded ]; then
  config="$src/datasets/configs/${mode}_ci.yaml"
  "$epc" build "$config" -o "$work/db.h5" --threads 2 > "$work/build.out" 2>&1 ||
    { cat "$work/build.out"; fail "epc build $config"; }
  "$epc" report "$work/db.h5" --eval "$src/datasets/evaluation/ci_small.yaml" -o "$work/report" \
    > "$work/report.out" 2>&1 || { cat "$work/report.out"; fail "epc report ($mode)"; }
  for f in report.json report.html fig_misses.png fig_tracking.png; do
    [ -s "$work/report/$f" ] || fail "missing $f"
  done
  grep -q "misses " "$work/report.out" || fail "no miss line: $(cat "$work/report.out")"
  check_build_coverage "$work/build.out" "$work/report/report.json"
  check_misses "$work/report"
  if [ "$mode" = full_state ]; then
    grep -q "velocity unbounded" "$work/report.out" || fail "full state: $(cat "$work/report.out")"
    /usr/bin/python3 - "$work/report/report.json" <<'PY' || fail "full-state JSON"
import json, sys
r = json.load(open(sys.argv[1]))
assert r["model"] == "full_state" and r["runs"][0]["model"] == "full_state"
m = r["misses"]
# The full-state problem bounds attitude, not velocity: no ratio anywhere.
assert m["velocity_bounded"] is False and all(x["velocity"] is None for x in m["records"])
assert m["acceleration_bounded"] is True
print("PASS full-state report:", r["summary"]["coverage"], "coverage")
PY
    exit 0
  fi
  # Cascaded: the per-trajectory inner counts add up to the total, one inner controller per
  # flight.
  /usr/bin/python3 - "$work/report/report.json" <<'PY' || fail "cascaded JSON"
import json, sys
r = json.load(open(sys.argv[1]))
i = r["inner_loop"]
assert r["model"] == "outer_loop" and i["database"] == "inner_loop" and i["controllers"] > 0
assert i["flights"] == len(r["trajectories"])
for key in ("queries", "hits", "fallback_calls"):
    assert sum(t["inner_loop"][key] for t in r["trajectories"]) == i[key], key
assert all(t["inner_loop"]["flights"] == 1 for t in r["trajectories"])
assert "inner-loop database 'inner_loop'" in r["plant"], r["plant"]
print("PASS cascaded report: outer", r["summary"]["coverage"], "inner", i["coverage"])
PY
  grep -q "inner 'inner_loop' coverage" "$work/report.out" || fail "no inner line"
  # --name picks the database: the inner one alone is refused, the outer one flies alone.
  "$epc" report "$work/db.h5" --eval "$src/datasets/evaluation/ci_small.yaml" -o "$work/inner" \
    --name inner_loop --no-figures > "$work/inner.out" 2>&1
  rc=$?
  [ $rc -eq 2 ] || fail "--name inner_loop: exit $rc, expected 2"
  grep -q "is an inner-loop (attitude) database" "$work/inner.out" || fail "$(cat "$work/inner.out")"
  [ -e "$work/inner" ] && fail "a refused report left $work/inner"
  "$epc" report "$work/db.h5" --eval "$src/datasets/evaluation/ci_small.yaml" -o "$work/alone" \
    --name outer_loop --no-figures > "$work/alone.out" 2>&1 || fail "--name outer_loop"
  grep -q "attitude PD" "$work/alone.out" || fail "no note for the outer database alone"
  /usr/bin/python3 -c "import json,sys; r=json.load(open(sys.argv[1])); assert r['inner_loop'] is None" \
    "$work/alone/report.json" || fail "the outer database alone has an inner loop"
  echo "PASS --name: inner_loop refused, outer_loop alone"
  exit 0
fi
[ "$mode" = outer ] || fail "unknown mode $mode"

"$epc" build "$src/datasets/configs/ci_small.yaml" -o "$work/db.h5" --threads 2 \
  > "$work/build.out" 2>&1 || { cat "$work/build.out"; fail "epc build"; }
# The project's own CI gate: the artifact it just built validates against its config.
"$epc" validate "$work/db.h5" --config "$src/datasets/configs/ci_small.yaml" > "$work/validate.out" 2>&1 ||
  { cat "$work/validate.out"; fail "epc validate on the freshly built database"; }
echo "PASS epc validate"
"$epc" report "$work/db.h5" --eval "$src/datasets/evaluation/ci_small.yaml" -o "$work/report" \
  --compare-strategy scan > "$work/report.out" 2>&1 || { cat "$work/report.out"; fail "epc report"; }
for f in report.json report.html fig_controllers.png fig_miss_map.png fig_tracking.png \
  fig_misses.png; do
  [ -s "$work/report/$f" ] || fail "missing $f"
done
echo "PASS report written"
grep -q "misses " "$work/report.out" || fail "no miss line: $(cat "$work/report.out")"
check_build_coverage "$work/build.out" "$work/report/report.json"
check_misses "$work/report"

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
