#!/usr/bin/env bash
# epc experiment end to end: the committed experiment files fly, their tables carry the
# report's qualitative results, the database controllers equal the exact MPC wherever they
# answer, and bad input exits 2 naming the file and key.
#   test_experiment.sh EPC SOURCE_DIR WORK_DIR
set -u
epc="$1"
src="$2"
work="$3"
rm -rf "$work" && mkdir -p "$work"
export SOURCE_DATE_EPOCH=1700000000
. "$(dirname "${BASH_SOURCE[0]}")/cli_helpers.sh"
exp="$src/datasets/experiments"

# Column of a row of the first table: $1 file, $2 controller name, $3 reference prefix,
# $4 field counted from the end of the name and reference (1 = MAE x).
field() {
  /usr/bin/python3 - "$@" <<'PY'
import sys
path, ctl, ref, col = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
for line in open(path):
    if line.startswith(ctl) and line[25:].startswith(ref):
        print(line[48:].split()[col - 1]); break
else:
    sys.exit("no row %s / %s" % (ctl, ref))
PY
}

# 1. Step responses: both controllers track, with comparable rise times (within 25 %).
"$epc" experiment "$exp/step_response.yaml" > "$work/step.txt" || fail "step_response"
grep -q "diverged" "$work/step.txt" && fail "a step response diverged"
/usr/bin/python3 - "$work/step.txt" <<'PY' || fail "rise times not comparable"
import sys
rise = {}
for line in open(sys.argv[1]):
    parts = line.split()
    if len(parts) >= 2 and "step" in line and line.rstrip().count(" ") and len(line) < 80:
        try: rise[(line[:25].strip(), line[25:48].strip())] = float(parts[-2])
        except ValueError: pass
for axis in "xyz":
    a, b = rise[("full-state MPC", axis + " step 1 m")], rise[("cascaded PD", axis + " step 1 m")]
    assert abs(a - b) <= 0.25 * b, (axis, a, b)
PY
echo "PASS step responses"

# 2-3. Feedforward cuts the cascaded EPC's error (outer MPC over the attitude MPC) at least
# threefold on every axis (4.8x, 3.4x and 3.7x when this was written), and the full-state
# controller's vertical error.
"$epc" experiment "$exp/polynomial_feedforward.yaml" --csv "$work/csv" > "$work/poly.txt" ||
  fail "polynomial_feedforward"
for col in 1 2 3; do
  off=$(field "$work/poly.txt" "cascaded, no ff" polynomial $col)
  on=$(field "$work/poly.txt" "cascaded, ff" polynomial $col)
  less_than "$(/usr/bin/python3 -c "print(3 * $on)")" "$off" || fail "cascaded ff $on vs $off (col $col)"
done
# The full-state controller, at least threefold on every axis: within the rotors' thrust (the
# 2 s flight: 14x, 14x, 19x when this was written) and on the 1.5 s flight, where a sixth of
# the steps saturate the rotors (6.5x, 6.0x, 16x). There the residual along the last plan is
# what makes it: along the reference the y error is three times larger (0.93 vs 2.89 cm).
for col in 1 2 3; do
  for ref in "polynomial 4 m 2 s" "polynomial 4 m 1.5 s"; do
    off=$(field "$work/poly.txt" "full-state, no ff" "$ref" $col)
    on=$(field "$work/poly.txt" "full-state, ff" "$ref" $col)
    less_than "$(/usr/bin/python3 -c "print(3 * $on)")" "$off" || fail "full-state ff $ref: $on vs $off (col $col)"
  done
done
plan=$(field "$work/poly.txt" "full-state, ff" "polynomial 4 m 1.5 s" 2)
along_ref=$(field "$work/poly.txt" "full-state ff, ref. path" "polynomial 4 m 1.5 s" 2)
less_than "$(/usr/bin/python3 -c "print(2 * $plan)")" "$along_ref" || fail "along the plan: y $plan vs $along_ref"
n=$(ls "$work/csv"/*.csv | wc -l)
[ "$n" -eq 12 ] || fail "expected 12 time series (2 references x 6 controllers), got $n"
head -1 "$work/csv/cascaded__ff__polynomial_4_m_1_5_s.csv" |
  grep -qx "t,x,y,z,x_ref,y_ref,z_ref,roll,pitch,yaw" ||
  fail "time-series header"
echo "PASS feedforward"

# 4. At 3.3 g, bounding the commanded acceleration keeps the altitude the unconstrained loop
# loses.
"$epc" experiment "$exp/aggressive_constraints.yaml" > "$work/agg.txt" || fail "aggressive"
zu=$(field "$work/agg.txt" "cascaded, unconstrained" "11.2 m/1.6 s" 3)
zc=$(field "$work/agg.txt" "cascaded, outer 14.6" "11.2 m/1.6 s" 3)
less_than "$(/usr/bin/python3 -c "print(2 * $zc)")" "$zu" || fail "constrained z $zc vs $zu"
echo "PASS constraints"

# 5. The database controllers answer as the exact MPC (compared on every hit).
# The cascaded build writes the outer and the inner database into one artifact.
"$epc" build "$src/datasets/configs/cascaded_ci.yaml" -o "$work/outer.h5" -q --threads 2 ||
  fail "epc build cascaded"
"$epc" inspect "$work/outer.h5" > "$work/inspect.txt" || fail "epc inspect"
grep -q "2 databases" "$work/inspect.txt" || fail "the cascaded artifact should hold 2 databases"
grep -q "database 'inner_loop': model inner_loop" "$work/inspect.txt" || fail "no inner database"
"$epc" build "$src/datasets/configs/full_state_ci.yaml" -o "$work/fs.h5" -q --threads 2 ||
  fail "epc build full state"
"$epc" experiment "$exp/step_6m.yaml" --database fse_db="$work/fs.h5" \
  --database cascaded_db="$work/outer.h5" > "$work/step6.txt" || fail "step_6m"
for ctl in "full-state EPC" "cascaded EPC"; do
  # The work table's row: ticks, QP solves, hits, fallbacks, checks per tick, median, p99,
  # max|u-u_QP|, inner.
  row=$(grep "^$ctl " "$work/step6.txt" | tail -1 | cut -c49-)
  hits=$(echo "$row" | awk '{print $3}')
  dev=$(echo "$row" | awk '{print $8}')
  [ "$hits" -gt 0 ] || fail "$ctl: no database hits"
  less_than "$dev" 1e-8 || fail "$ctl deviates from the exact MPC by $dev"
done
echo "PASS database = exact MPC"

# The cascaded EPC as onboard: both databases of the artifact, inner loop included.
cat > "$work/cascaded.yaml" <<YAML
title: cascaded EPC
vehicle: $src/datasets/vehicles/hexarotor.yaml
simulator: {physics_rate: 1000, inner_rate: 200, outer_rate: 100, max_tilt: 1.0}
references:
  - name: circle
    trajectory:
      - {family: circle, count: 1, seed: 1, radius: 1.5, speed: 1.5, height: 1, duration: 6}
controllers:
  - id: cas
    name: cascaded EPC
    kind: epc
    problem: $src/datasets/problems/outer_loop.yaml
    database: $work/outer.h5
    inner: {problem: $src/datasets/problems/inner_loop.yaml, database: $work/outer.h5}
YAML
"$epc" experiment "$work/cascaded.yaml" > "$work/cascaded.txt" || fail "cascaded EPC experiment"
grep "^cascaded EPC  *circle" "$work/cascaded.txt" | head -1 | grep -q "tracked" || fail "cascaded EPC did not track"
inner_hits=$(grep "^cascaded EPC  *circle" "$work/cascaded.txt" | tail -1 | sed -n 's/.*ticks, \([0-9]*\) hits.*/\1/p')
[ "${inner_hits:-0}" -gt 0 ] || fail "the inner database answered nothing"
echo "PASS cascaded EPC"

# Errors: exit 2, naming what is wrong.
expect_error() {  # $1 expected text, rest: command
  local want="$1"; shift
  "$@" > "$work/err.out" 2>&1
  local rc=$?
  [ $rc -eq 2 ] || { cat "$work/err.out"; fail "exit $rc, expected 2: $*"; }
  grep -q -- "$want" "$work/err.out" || { cat "$work/err.out"; fail "message lacks '$want'"; }
}
sed "s/kind: pd/kind: lqr/; s#\.\./#$src/datasets/#" "$exp/step_response.yaml" > "$work/bad_kind.yaml"
expect_error "bad_kind.yaml:" "$epc" experiment "$work/bad_kind.yaml"
expect_error "names no controller" "$epc" experiment "$exp/step_6m.yaml" --database nope=x.h5
expect_error "ID=PATH" "$epc" experiment "$exp/step_6m.yaml" --database fse_db
expect_error "needs a database" "$epc" experiment "$exp/step_6m.yaml"
expect_error "not epc" "$epc" experiment "$exp/step_6m.yaml" --database pd="$work/fs.h5"
# Cascaded build configs: an inner problem of the wrong model, an inner block without one.
cat > "$work/bad_inner.yaml" <<YAML
vehicle: $src/datasets/vehicles/hexarotor.yaml
problem: $src/datasets/problems/outer_loop.yaml
inner_problem: $src/datasets/problems/outer_loop.yaml
exploration: $src/datasets/explorations/cascaded_ci.yaml
YAML
expect_error "bad_inner.yaml:" "$epc" build "$work/bad_inner.yaml" -o "$work/bad.h5"
grep -q "an inner_loop problem" "$work/err.out" || fail "inner problem message"
sed "s#\.\./#$src/datasets/#" "$src/datasets/configs/cascaded_ci.yaml" | grep -v inner_problem \
  > "$work/no_inner.yaml"
expect_error "no inner_problem" "$epc" build "$work/no_inner.yaml" -o "$work/bad.h5"
[ ! -e "$work/bad.h5" ] || fail "a failed build left an artifact"
echo "PASS errors"
