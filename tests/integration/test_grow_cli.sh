#!/usr/bin/env bash
# Growth in flight (report Alg. 1) end to end through `epc simulate --grow` and `epc report
# --grow`: a database grown
# from empty along a back-and-forth line answers the second half of the flight, its artifact
# passes `epc validate` and is byte-identical when grown again; grown further from it along a
# circle under a size limit, the least recently used entries go and the result validates;
# anticipation misses fewer ticks than Alg. 1 alone;
# bad growth options exit 2 before flying and write nothing.
#   test_grow_cli.sh EPC SOURCE_DIR WORK_DIR
set -u -o pipefail
EPC=$1
SRC=$2
W=$3
rm -rf "$W" && mkdir -p "$W"
CFG="$SRC/datasets/configs/default.yaml"
export SOURCE_DATE_EPOCH=1700000000

. "$(dirname "${BASH_SOURCE[0]}")/cli_helpers.sh"

# field FILE LABEL N: the N-th whitespace-separated word after LABEL on its line.
field() { grep -F -- "$2" "$1" | head -n 1 | sed -e "s/.*$2//" | awk -v n="$3" '{print $n}'; }

# 1. From empty along the line: the worker's controllers answer the second half.
run line simulate "$CFG" --trajectory line --length 3 --segment-time 1.4 --duration 8 --grow \
  --save-grown "$W/line.h5"
expect_rc line 0 "epc simulate --grow along the line"
added=$(field "$W/line.out" "controllers " 5)
half=$(field "$W/line.out" "second half " 7 | tr -d '(%)')
[ -n "$added" ] && [ "$added" -gt 0 ] || fail "no controller added ($added)"
less_than 99.0 "$half" || fail "second-half coverage $half % of a grown database"
[ -s "$W/line.h5" ] || fail "no grown artifact"
pass "grown from empty: $added controllers, second half $half % from the database"

run validate_line validate "$W/line.h5"
expect_rc validate_line 0 "epc validate on the grown artifact"
pass "the grown artifact validates"

run again simulate "$CFG" --trajectory line --length 3 --segment-time 1.4 --duration 8 --grow \
  --save-grown "$W/line2.h5"
expect_rc again 0 "second growth"
# (the worker's wall time is the one figure that may differ)
cmp -s <(grep -v "grown database\|worker time" "$W/line.out") \
  <(grep -v "grown database\|worker time" "$W/again.out") ||
  fail "two growths printed different figures"
cmp -s "$W/line.h5" "$W/line2.h5" || fail "two growths wrote different artifacts"
pass "growth is deterministic (output and artifact bytes)"

# 2. From the grown artifact along a circle, at most 6 entries per table.
run circle simulate "$CFG" --trajectory circle --radius 1.5 --speed 1.65 --duration 8 --grow \
  --database "$W/line.h5" --max-controllers 6 --save-grown "$W/circle.h5"
expect_rc circle 0 "epc simulate --grow from an artifact with --max-controllers"
evicted=$(field "$W/circle.out" "controllers " 7)
[ -n "$evicted" ] && [ "$evicted" -gt 0 ] || fail "nothing evicted at 6 per table ($evicted)"
grep -qF "from $W/line.h5, last-use order, at most 6 entries" "$W/circle.out" ||
  fail "the growth line does not name the prior and the limit"
run validate_circle validate "$W/circle.h5"
expect_rc validate_circle 0 "epc validate on the bounded grown artifact"
run inspect inspect --json "$W/circle.h5"
expect_rc inspect 0 "epc inspect"
/usr/bin/python3 - "$W/inspect.out" <<'PY' || fail "table sizes of the bounded artifact"
import json, sys
d = json.load(open(sys.argv[1]))
def walk(x):
    if isinstance(x, dict):
        for k, v in x.items():
            if k == "entries" and isinstance(v, int):
                yield v
            else:
                yield from walk(v)
    elif isinstance(x, list):
        for v in x:
            yield from walk(v)
sizes = list(walk(d))
assert sizes and max(sizes) <= 6, sizes
print("table entries", sizes)
PY
pass "grown from an artifact under a limit: $evicted evicted, every table within 6, validates"

# 2b. The compute-latency model: commands 30 ms late (3 periods) still fly, deterministically.
run late simulate "$CFG" --trajectory line --length 3 --segment-time 1.4 --duration 4 --grow \
  --latency 0.03
expect_rc late 0 "epc simulate --grow --latency 0.03"
grep -qF "compute latency   0.0300 s" "$W/late.out" || fail "no latency line"
run late2 simulate "$CFG" --trajectory line --length 3 --segment-time 1.4 --duration 4 --grow \
  --latency 0.03
cmp -s <(grep -v "worker time" "$W/late.out") <(grep -v "worker time" "$W/late2.out") ||
  fail "a fixed latency must be deterministic"
pass "a fixed compute latency flies and is deterministic"

# 2c. Anticipation: the same circle from empty with its misses' plans and estimate errors
# solved ahead misses fewer ticks than Alg. 1 alone and counts what it added (its determinism
# is tests/unit/test_anticipation.cpp's).
run alg1 simulate "$CFG" --trajectory circle --radius 2 --speed 2.5 --duration 4 --grow
expect_rc alg1 0 "epc simulate --grow along the circle"
run ahead simulate "$CFG" --trajectory circle --radius 2 --speed 2.5 --duration 4 --grow \
  --anticipate 10 --perturb 4 --perturb-sigma 0.3
expect_rc ahead 0 "epc simulate --grow --anticipate"
miss_alg1=$(field "$W/alg1.out" "queries " 8)
miss_ahead=$(field "$W/ahead.out" "queries " 8)
[ -n "$miss_alg1" ] && [ -n "$miss_ahead" ] && [ "$miss_ahead" -lt "$miss_alg1" ] ||
  fail "anticipation did not miss fewer ticks ($miss_ahead against $miss_alg1)"
anticipated=$(field "$W/ahead.out" "anticipation " 12)
[ -n "$anticipated" ] && [ "$anticipated" -gt 0 ] || fail "no anticipated controller ($anticipated)"
pass "anticipation: $miss_ahead misses against $miss_alg1, $anticipated controllers added ahead"

# 3. epc report --grow --from-empty on the CI evaluation set: the artifact gives the problem and
# the plant; report.json says what grew, its coverage is the tick logs' and the second-half
# figure is recounted from them; the grown database validates.
run report report "$W/line.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" -o "$W/report" \
  --grow --from-empty --no-figures --save-grown "$W/report.h5"
expect_rc report 0 "epc report --grow --from-empty"
/usr/bin/python3 - "$W/report" <<'PY' || fail "report.json of a grown run"
import csv, glob, json, os, sys
d = json.load(open(os.path.join(sys.argv[1], "report.json")))
g = d["runs"][0]["growth"]
assert g["from"] == "empty" and g["controllers_added"] > 0 and g["solve_failures"] == 0, g
files = sorted(glob.glob(os.path.join(sys.argv[1], "ticks", "run0_*.csv")))
assert len(files) == len(g["controllers_after"]) > 1, (len(files), g)
assert g["controllers_after"] == sorted(g["controllers_after"]), "an unbounded growth only adds"
ticks = hits = half = half_hits = 0
worst = 1.0
for f in files:
    s = [int(r["status"]) for r in csv.DictReader(open(f))]
    ticks += len(s)
    hits += s.count(0)
    h = s[len(s) // 2:]
    half += len(h)
    half_hits += h.count(0)
    worst = min(worst, h.count(0) / len(h))
assert abs(d["summary"]["coverage"] - hits / ticks) < 1e-12, (d["summary"]["coverage"], hits, ticks)
assert abs(g["second_half_coverage"] - half_hits / half) < 1e-12, g
assert abs(g["worst_second_half_coverage"] - worst) < 1e-12, g
assert g["second_half_coverage"] >= 0.98, g
entries, oriented = d["runs"][0]["summary"]["controllers"], g["controllers_after"][-1]
assert entries <= oriented <= 2 * entries, (entries, oriented)  # an entry is one or two
print("grown", g["controllers_added"], "second half", g["second_half_coverage"])
PY
run validate_report validate "$W/report.h5"
expect_rc validate_report 0 "epc validate on the database epc report grew"
run frozen report "$W/line.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" -o "$W/frozen" \
  --no-figures
expect_rc frozen 0 "a frozen report"
/usr/bin/python3 -c "import json,sys; assert json.load(open(sys.argv[1]))['runs'][0]['growth'] is None" \
  "$W/frozen/report.json" || fail "a frozen run's growth must be null"
pass "epc report --grow: growth figures recounted from the ticks, the grown database validates"

# 4. Bad options: exit 2, name the option, fly nothing, write nothing.
run no_grow simulate "$CFG" --max-controllers 5 --duration 1
expect_rc no_grow 2 "--max-controllers without --grow"
expect_err no_grow "need --grow" "--max-controllers without --grow"
run bad_order simulate "$CFG" --grow --order sideways --duration 1 --save-grown "$W/bad.h5"
expect_rc bad_order 2 "--order sideways"
expect_err bad_order "--order 'sideways'" "--order sideways"
run bad_dir simulate "$CFG" --grow --duration 1 --save-grown "$W/missing/out.h5"
expect_rc bad_dir 2 "--save-grown into a missing folder"
expect_err bad_dir "--save-grown" "--save-grown into a missing folder"
run latency_no_db simulate "$CFG" --latency 0.03 --duration 1
expect_rc latency_no_db 2 "--latency under the exact MPC"
expect_err latency_no_db "--latency" "--latency under the exact MPC"
run report_eform report "$W/line.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" \
  -o "$W/r3" --grow --strategy eform
expect_rc report_eform 2 "epc report --grow --strategy eform"
expect_err report_eform "eform" "epc report --grow --strategy eform"
run no_grow_ahead simulate "$CFG" --anticipate 3 --duration 1
expect_rc no_grow_ahead 2 "--anticipate without --grow"
expect_err no_grow_ahead "need --grow" "--anticipate without --grow"
run bad_sigma report "$W/line.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" -o "$W/r4" \
  --grow --perturb 2 --perturb-sigma 1,2
expect_rc bad_sigma 2 "--perturb-sigma of two values"
expect_err bad_sigma "--perturb-sigma: expected one standard deviation or 6" "--perturb-sigma 1,2"
run report_no_grow report "$W/line.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" \
  -o "$W/r2" --from-empty
expect_rc report_no_grow 2 "epc report --from-empty without --grow"
expect_err report_no_grow "need --grow" "epc report --from-empty without --grow"
no_output "$W/bad.h5" "$W/missing" "$W/r2" "$W/r3" "$W/r4"
pass "bad growth options exit 2 naming the option, writing nothing"
