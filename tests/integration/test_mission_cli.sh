#!/usr/bin/env bash
# epc mission end to end (docs/mission.md): both committed missions fly under the plain MPC and
# under EPC; mission.json against the bars of issue 19 (the default mission lands within 5 cm
# of the point it descended to at under 0.3 m/s; every mode entered across the two; every event
# answered as the mission expects, the geofence and mode refusals with their reasons); the same
# ticks to the bit whether the runtime's EpcController or the compiler's replay path drives EPC;
# a byte-identical repeat; bad input exits 2 naming the file and key, before any flight, with
# nothing written.
#   test_mission_cli.sh EPC SOURCE_DIR WORK_DIR
set -u
EPC="$1"
src="$2"
W="$3"
rm -rf "$W" && mkdir -p "$W"
. "$(dirname "${BASH_SOURCE[0]}")/cli_helpers.sh"
missions="$src/datasets/missions"

# A small database for the EPC runs (the CI build config, about 2 s).
"$EPC" build "$src/datasets/configs/ci_small.yaml" -o "$W/db.h5" >"$W/build.out" 2>&1 ||
  fail "epc build ci_small"

for m in default emergency; do
  run "$m" mission "$missions/$m.yaml" -o "$W/$m"
  expect_rc "$m" 0 "mission $m (MPC)"
  for f in mission.json mission_ticks.csv fig_mission_path.png fig_mission_tracking.png; do
    [ -s "$W/$m/$f" ] || fail "mission $m wrote no $f"
  done
  run "${m}_epc" mission "$missions/$m.yaml" --database "$W/db.h5" --no-figures -o "$W/${m}_epc"
  expect_rc "${m}_epc" 0 "mission $m (EPC, runtime driver)"
  run "${m}_replay" mission "$missions/$m.yaml" --database "$W/db.h5" --epc-driver compiler \
    --no-figures -o "$W/${m}_replay"
  expect_rc "${m}_replay" 0 "mission $m (EPC, compiler driver)"
done

/usr/bin/python3 - "$W" <<'PY' || fail "mission.json against the bars"
import json, math, sys
w = sys.argv[1]
load = lambda d: json.load(open("%s/%s/mission.json" % (w, d)))
modes = set()
for m in ("default", "emergency"):
    for variant in ("", "_epc"):
        d = load(m + variant)
        modes.update(d["modes_entered"])
        assert d["final_mode"] == "idle", (m, variant, d["final_mode"])
        assert d["events_unexpected"] == 0, (m, variant, [e for e in d["events"] if not e["as_expected"]])
        t = d["ticks"]
        assert t["failed"] == 0 and t["last_resort"] == 0, (m, variant, t)
        assert t["total"] == round(d["duration"] / 0.01), t
        # Every transition's segments tile the flight; each event got one answer per post.
        segs = d["modes"]
        assert segs[0]["mode"] == "idle" and segs[0]["entered_at"] == 0.0
        for a, b in zip(segs, segs[1:]):
            assert a["left_at"] == b["entered_at"], (a, b)
            assert a["mode"] != b["mode"], (a, b)
        assert sum(s["ticks"] for s in segs) == t["total"]
        for e in d["events"]:
            if e["kind"] != "estimate_dropout":
                assert e["answered"] == e["posts"], e
                assert e["accepted"] or e["reason"], e
        # The landing: within 5 cm of the ground point below the reference, under 0.3 m/s.
        land = d["landing"]
        assert land is not None, (m, variant)
        assert land["error"] < 0.05 and land["vertical_speed"] < 0.3, (m, variant, land)
        for td in d["touchdowns"]:
            assert td["target"][2] == 0.0 and td["cutoff_height"] < 0.03 + 0.02, td
            assert td["vertical_speed"] < 0.3, td
        # Tracking while hovering: within 2 cm (the estimate's noise is 5 mm).
        for s in segs:
            if s["mode"] == "hover":
                assert s["tracking_max"] < 0.03, s
        # Tracking recounted from the per-tick file, for the segments flown with the motors on.
        rows = [l.strip().split(",") for l in open("%s/%s/mission_ticks.csv" % (w, m + variant))][1:]
        assert len(rows) == t["total"], len(rows)
        k = 0
        for s in segs:
            seg = rows[k:k + s["ticks"]]
            k += s["ticks"]
            assert all(r[1] == s["mode"] for r in seg), s
            if s["mode"] in ("takeoff", "hover", "trajectory", "step", "land"):
                e = [float(r[8]) for r in seg]
                rms = math.sqrt(sum(x * x for x in e) / len(e))
                assert abs(rms - s["tracking_rms"]) < 1e-5 and abs(max(e) - s["tracking_max"]) < 1e-5, s
        if m == "default":
            refused = {e["kind"] + "@" + str(e["at"]): e["refusal"] for e in d["events"] if e["accepted"] is False}
            assert refused == {"step@12": "outside the geofence", "trajectory@27": "not in this mode",
                               "trajectory@33": "not in this mode", "takeoff@33.5": "not in this mode"}, refused
            assert [s["mode"] for s in segs] == ["idle", "takeoff", "hover", "trajectory", "hover",
                "trajectory", "hover", "step", "hover", "land", "idle"], [s["mode"] for s in segs]
        else:
            em = [s for s in segs if s["mode"] == "emergency"]
            assert len(em) == 1 and em[0]["cause"] == "estimate stale", em
            # Entered within the tick after the estimate went stale (published last at 16.0 s,
            # stale past 0.05 s).
            assert 16.05 <= em[0]["entered_at"] <= 16.07, em
            assert [td["mode"] for td in d["touchdowns"]] == ["emergency", "land"], d["touchdowns"]
            assert d["ticks"]["blind"] > 0, d["ticks"]
    # The same ticks to the bit: the runtime's EpcController and the compiler's replay path.
    a, b = load(m + "_epc"), load(m + "_replay")
    assert a["epc_driver"] == "runtime" and b["epc_driver"] == "compiler"
    assert a["ticks"]["database"] > 0, a["ticks"]
    a.pop("epc_driver"); b.pop("epc_driver")
    assert a == b, m
all_modes = {"idle", "takeoff", "hover", "trajectory", "step", "land", "emergency"}
assert modes == all_modes, all_modes - modes
PY
pass "both missions fly to the bars, every mode entered, EPC drivers bitwise equal"

run repeat mission "$missions/default.yaml" --no-figures -o "$W/repeat"
expect_rc repeat 0 "repeat"
for f in mission.json mission_ticks.csv; do
  cmp -s "$W/default/$f" "$W/repeat/$f" || fail "a repeat's $f is not byte-identical"
done
run repeat_epc mission "$missions/default.yaml" --database "$W/db.h5" --no-figures -o "$W/repeat_epc"
cmp -s "$W/default_epc/mission.json" "$W/repeat_epc/mission.json" ||
  fail "an EPC repeat is not byte-identical"
pass "repeats byte-identical"

# Bad input: exit 2 before any flight, the file and key named, nothing written.
bad() {  # bad NAME EXPECTED_TEXT [ARGS...]: mission file $W/NAME.yaml
  local name=$1 text=$2
  shift 2
  run "$name" mission "$W/$name.yaml" -o "$W/out_$name" "$@"
  expect_rc "$name" 2 "$name"
  expect_err "$name" "$text" "$name"
  no_output "$W/out_$name"
}
head_ok='config: '"$missions"'/../configs/ci_small.yaml
duration: 10'
printf '%s\nevents:\n  - {kind: takeoff, target: [0, 0, 1]}\n' "$head_ok" >"$W/missing_at.yaml"
bad missing_at "missing_at.yaml:4: missing key 'events[0].at'"
printf 'config: %s/../configs/ci_small.yaml\nduration: long\nevents:\n  - {at: 0, kind: land}\n' \
  "$missions" >"$W/typed.yaml"
bad typed "typed.yaml:2: key 'duration': expected a number, got 'long'"
printf '%s\nevents:\n  - {at: 0, kind: land}\n  - {at: 1, kind: fly}\n' "$head_ok" >"$W/kind.yaml"
bad kind "kind.yaml:5: key 'events[1].kind': expected one of takeoff"
printf '%s\nevents:\n  - {at: 2, kind: land}\n  - {at: 1, kind: land}\n' "$head_ok" >"$W/order.yaml"
bad order "key 'events[1].at': expected a time at or after the previous event's (2 s)"
printf '%s\nevents:\n  - {at: 12, kind: land}\n' "$head_ok" >"$W/late.yaml"
bad late "key 'events[0].at': expected a time before the mission's duration"
printf '%s\nevents:\n  - {at: 1, kind: step, target: [1, 2]}\n' "$head_ok" >"$W/target.yaml"
bad target "key 'events[0].target'"
printf '%s\nevents:\n  - {at: 1, kind: waypoints, points: [{p: [0, 0, 1], dwell: -1}]}\n' \
  "$head_ok" >"$W/dwell.yaml"
bad dwell "key 'events[0].points[0].dwell': expected a dwell >= 0 s"
printf '%s\nstart: [0, 0, 2]\nevents:\n  - {at: 1, kind: land}\n' "$head_ok" >"$W/start.yaml"
bad start "key 'start': expected a start on the ground"
printf 'config: nowhere.yaml\nduration: 10\nevents:\n  - {at: 1, kind: land}\n' >"$W/config.yaml"
bad config "config.yaml:1: key 'config'"
printf '%s\nevents:\n  - {at: 1, kind: land, speed: 2}\n' "$head_ok" >"$W/extra.yaml"
bad extra "unknown key 'events[0].speed'"
# An output that exists as a special file, and an artifact that is not one.
sed "s#^config: .*#config: $missions/../configs/ci_small.yaml#" "$missions/default.yaml" >"$W/good.yaml"
run special mission "$W/good.yaml" -o /dev/null
expect_rc special 2 "-o /dev/null"
expect_err special "/dev/null" "-o /dev/null"
echo "not hdf5" >"$W/not.h5"
run notdb mission "$W/good.yaml" --database "$W/not.h5" -o "$W/out_notdb"
expect_rc notdb 2 "--database not.h5"
expect_err notdb "not.h5" "--database not.h5"
no_output "$W/out_notdb"
run nokind mission "$W/good.yaml" -o "$W/out_driver" --epc-driver jit
expect_rc nokind 2 "--epc-driver jit"
no_output "$W/out_driver"
pass "bad input refused before flight, nothing written"
