#!/usr/bin/env bash
# End-to-end checks of the `epc build` / `epc merge` contracts on the small test config:
# byte-identical artifacts whatever the thread count, nothing half-written after kill -9,
# SIGINT/SIGTERM checkpoints that --resume continues to the identical artifact, shards that
# merge, config errors that name file:line and key, help texts and the build summary.
#
# usage: test_build_cli.sh EPC SOURCE_DIR WORK_DIR [MODE...]
#   MODE: determinism, interrupt, shards, errors, references, grow, mpi, or all (default). Each mode works in its
#   own WORK_DIR/MODE, cleaned at its start, so the modes can run as separate CTest entries.
set -u -o pipefail

if [ $# -lt 3 ]; then
  echo "usage: $0 EPC SOURCE_DIR WORK_DIR [determinism|interrupt|shards|errors|references|grow|mpi|all]..." >&2
  exit 2
fi
EPC=$1
SRC=$2
WORK=$3
shift 3
MODES=("$@")
[ ${#MODES[@]} -eq 0 ] && MODES=(all)

CONFIG=$SRC/datasets/configs/ci_small.yaml
# The artifact's only time-dependent bytes are its created_utc attribute; this fixes them.
export SOURCE_DATE_EPOCH=1700000000

. "$(dirname "${BASH_SOURCE[0]}")/cli_helpers.sh"

# expect_grep NAME STREAM(out|err) FIXED_STRING WHAT
expect_grep() {
  if ! grep -qF -- "$3" "$D/$1.$2"; then
    echo "  std$2:"
    show "$D/$1.$2"
    fail "$4: std$2 does not contain '$3'"
  fi
}

# same FILE_A FILE_B WHAT: byte-identical artifacts.
same() {
  [ -f "$1" ] || fail "$3: $1 was not written"
  [ -f "$2" ] || fail "$3: $2 was not written"
  if ! cmp "$1" "$2"; then
    fail "$3: $1 and $2 differ"
  fi
}

# controllers_of NAME: the 'total N' of a build summary in $D/NAME.out.
controllers_of() {
  sed -n 's/^  controllers .*total \([0-9][0-9]*\),.*/\1/p' "$D/$1.out"
}

# make_dir MODE: a fresh work dir $D (= $W) for MODE.
make_dir() {
  D=$WORK/$1
  W=$D  # where cli_helpers' run keeps the streams
  rm -rf "$D"
  mkdir -p "$D" || fail "cannot create $D"
}

# reference: the uninterrupted one-thread build of ci_small (seed 0) into $D/ref.h5.
reference() {
  run ref build "$CONFIG" -o "$D/ref.h5" --threads 1 --seed 0 --no-evaluation -q
  expect_rc ref 0 "reference build (--threads 1)"
  [ -f "$D/ref.h5" ] || fail "reference build: $D/ref.h5 not written"
}

# A top-level config in $D naming the ci_small vehicle, problem and evaluation by absolute path
# (relative paths resolve against the config's own folder) with the given problem and
# exploration files. write_config OUT PROBLEM EXPLORATION
write_config() {
  cat >"$1" <<EOF
vehicle: $SRC/datasets/vehicles/hexarotor.yaml
problem: $2
exploration: $3
evaluation: $SRC/datasets/evaluation/ci_small.yaml
EOF
}

# ---------------------------------------------------------------------------------------
# 1. Determinism: --threads 1 and --threads 2 give the same bytes; another seed does not.
mode_determinism() {
  make_dir determinism
  reference
  run t2 build "$CONFIG" -o "$D/t2.h5" --threads 2 --seed 0 --no-evaluation -q
  expect_rc t2 0 "build --threads 2"
  same "$D/ref.h5" "$D/t2.h5" "determinism (--threads 1 vs --threads 2)"
  pass "determinism: --threads 1 and --threads 2 artifacts are byte-identical"

  run s1 build "$CONFIG" -o "$D/s1.h5" --threads 2 --seed 1 --no-evaluation -q
  expect_rc s1 0 "build --seed 1"
  [ -f "$D/s1.h5" ] || fail "build --seed 1: no artifact"
  if cmp -s "$D/ref.h5" "$D/s1.h5"; then
    fail "determinism: --seed 1 gives the same bytes as --seed 0 (the seed is ignored)"
  fi
  pass "determinism: --seed 1 gives a different artifact"
  for f in "$D"/*; do
    case $f in
      *.h5 | *.out | *.err) ;;
      *) fail "determinism: leftover file $f after successful builds" ;;
    esac
  done
  pass "determinism: no checkpoint or temporary file left after successful builds"
}

# ---------------------------------------------------------------------------------------
# 2-4. Interruption and resume.

# A longer copy of the config (five times the trajectories) for when a build outruns the
# kill. Sets LONG_CONFIG and builds its uninterrupted reference LONG_REF once.
LONG_CONFIG=""
LONG_REF=""
long_config() {
  [ -n "$LONG_CONFIG" ] && return 0
  sed -e 's/^\(  *count:\) *40/\1 200/' "$SRC/datasets/explorations/ci_small.yaml" \
    >"$D/long_exploration.yaml"
  grep -q 'count: 200' "$D/long_exploration.yaml" || fail "could not lengthen the exploration"
  LONG_CONFIG=$D/long.yaml
  write_config "$LONG_CONFIG" "$SRC/datasets/problems/outer_loop.yaml" "$D/long_exploration.yaml"
  LONG_REF=$D/long_ref.h5
  run long_ref build "$LONG_CONFIG" -o "$LONG_REF" --threads 1 --no-evaluation -q
  expect_rc long_ref 0 "reference build of the longer config"
}

# interrupt SIGNAL TAG CONFIG: starts a one-thread build of CONFIG into $D/TAG/out.h5, waits
# for its first checkpoint, sends SIGNAL while the process is still running. Sets IRC to the
# build's exit status, or returns 3 if the build finished before the signal could land.
interrupt() {
  local sig=$1 tag=$2 config=$3
  local dir=$D/$tag
  rm -rf "$dir"
  mkdir -p "$dir"
  OUT=$dir/out.h5
  CKPT=$OUT.checkpoint
  "$EPC" build "$config" -o "$OUT" --threads 1 --checkpoint-interval 0.05 --no-evaluation \
    >"$dir/build.out" 2>"$dir/build.err" &
  local pid=$!
  local n=0
  while [ ! -e "$CKPT" ]; do
    if ! kill -0 "$pid" 2>/dev/null; then break; fi
    n=$((n + 1))
    if [ $n -gt 6000 ]; then
      kill -9 "$pid" 2>/dev/null
      wait "$pid" 2>/dev/null
      fail "$tag: no checkpoint $CKPT after 120 s"
    fi
    sleep 0.02
  done
  if ! kill "-$sig" "$pid" 2>/dev/null; then
    wait "$pid"
    IRC=$?
    echo "  note: $tag: the build exited (status $IRC) before SIG$sig could be sent"
    return 3
  fi
  wait "$pid"
  IRC=$?
  if [ "$IRC" -eq 0 ]; then
    echo "  note: $tag: the build completed before SIG$sig took effect"
    return 3
  fi
  return 0
}

# interrupt_with_retry SIGNAL TAG: interrupt on ci_small; on a race, once more on the longer
# config. Sets REF to the matching uninterrupted artifact and ICONFIG to the config used.
interrupt_with_retry() {
  ICONFIG=$CONFIG
  REF=$D/ref.h5
  if interrupt "$1" "$2" "$ICONFIG"; then return 0; fi
  long_config
  ICONFIG=$LONG_CONFIG
  REF=$LONG_REF
  if interrupt "$1" "$2" "$ICONFIG"; then return 0; fi
  fail "$2: the build finished before SIG$1 could land, even on the longer config"
}

# resume_and_compare TAG THREADS: --resume the build of $OUT and compare with $REF.
resume_and_compare() {
  local tag=$1 threads=$2
  local dir=$D/$tag
  "$EPC" build "$ICONFIG" -o "$OUT" --threads "$threads" --resume --no-evaluation \
    >"$dir/resume.out" 2>"$dir/resume.err"
  local rc=$?
  if [ $rc -ne 0 ]; then
    show "$dir/resume.err"
    fail "$tag: --resume exited $rc"
  fi
  if ! grep -q "resuming at trajectory [0-9]" "$dir/resume.err"; then
    show "$dir/resume.err"
    fail "$tag: --resume did not continue from the checkpoint (no 'resuming at trajectory')"
  fi
  same "$REF" "$OUT" "$tag: resumed artifact vs uninterrupted build"
  [ -e "$CKPT" ] && fail "$tag: the checkpoint $CKPT is still there after a completed build"
  pass "$tag: --resume (--threads $threads) gives the artifact of the uninterrupted build"
}

# no_artifact TAG: after an interruption nothing but the checkpoint may carry the output's name.
no_artifact() {
  local tag=$1 f
  [ -e "$OUT" ] && fail "$tag: $OUT exists after the interruption (half-written artifact?)"
  for f in "$(dirname "$OUT")"/out.h5*; do
    [ -e "$f" ] || continue
    case $f in
      "$CKPT") ;;
      # kill -9 can land inside a checkpoint write; its temporary is not an artifact.
      "$CKPT".tmp.*) echo "  note: $tag: the interrupted checkpoint write left $f" ;;
      *) fail "$tag: leftover file $f after the interruption" ;;
    esac
  done
  [ -f "$CKPT" ] || fail "$tag: no checkpoint $CKPT after the interruption"
}

mode_interrupt() {
  make_dir interrupt
  reference

  # 2. kill -9: nothing is half-written, and --resume continues from the last checkpoint.
  interrupt_with_retry 9 kill9
  [ "$IRC" -eq 137 ] || fail "kill9: exit status $IRC, expected 137 (killed by SIGKILL)"
  no_artifact kill9
  pass "kill9: killed while running; no artifact or temporary left, only the checkpoint"
  cp "$CKPT" "$D/seed0.checkpoint" || fail "kill9: cannot copy the checkpoint"
  local seed0_config=$ICONFIG
  resume_and_compare kill9 1

  # 3. SIGINT and SIGTERM: exit 128+signal, a checkpoint, a hint to --resume.
  local sig code tag threads
  for sig in INT TERM; do
    if [ $sig = INT ]; then code=130 tag=sigint threads=1; else code=143 tag=sigterm threads=2; fi
    interrupt_with_retry $sig $tag
    if [ "$IRC" -ne $code ]; then
      show "$D/$tag/build.err"
      fail "$tag: exit status $IRC, expected $code"
    fi
    if ! grep -qF -- "--resume" "$D/$tag/build.err"; then
      show "$D/$tag/build.err"
      fail "$tag: stderr does not mention --resume"
    fi
    no_artifact $tag
    pass "$tag: exit $code, checkpoint written, stderr mentions --resume, no artifact"
    resume_and_compare $tag $threads
  done

  # 4. A checkpoint of another seed is refused (exit 2, naming it), and left alone.
  [ -f "$D/seed0.checkpoint" ] || fail "mismatch: no saved copy of the kill9 checkpoint"
  run mismatch build "$seed0_config" -o "$D/mismatch.h5" --seed 1 --threads 1 --resume \
    --checkpoint "$D/seed0.checkpoint" --no-evaluation -q
  expect_rc mismatch 2 "--resume --seed 1 with a checkpoint of seed 0"
  expect_grep mismatch err "$D/seed0.checkpoint" "--resume with a checkpoint of another seed"
  [ -e "$D/mismatch.h5" ] && fail "mismatch: an artifact was written despite the refused checkpoint"
  [ -f "$D/seed0.checkpoint" ] || fail "mismatch: the refused checkpoint was removed"
  pass "mismatch: a checkpoint of another seed is refused (exit 2, named), nothing written"

  # A truncated checkpoint and one that is not a checkpoint at all: refused, exit 2, named.
  local size bad
  size=$(wc -c <"$D/seed0.checkpoint")
  head -c $((size / 2)) "$D/seed0.checkpoint" >"$D/truncated.checkpoint"
  echo "not a checkpoint" >"$D/garbage.checkpoint"
  for bad in truncated garbage; do
    run $bad build "$seed0_config" -o "$D/$bad.h5" --threads 1 --resume \
      --checkpoint "$D/$bad.checkpoint" --no-evaluation -q
    expect_rc $bad 2 "--resume with a $bad checkpoint"
    expect_grep $bad err "$D/$bad.checkpoint" "--resume with a $bad checkpoint"
    [ -e "$D/$bad.h5" ] && fail "$bad: an artifact was written despite the refused checkpoint"
  done
  pass "corrupt: truncated and garbage checkpoints are refused (exit 2, named), nothing written"

  # --resume without a checkpoint starts from the beginning, with a note.
  run nockpt build "$CONFIG" -o "$D/nockpt.h5" --threads 1 --resume --no-evaluation
  expect_rc nockpt 0 "--resume with no checkpoint"
  expect_grep nockpt err "starting from the beginning" "--resume with no checkpoint"
  same "$D/ref.h5" "$D/nockpt.h5" "--resume with no checkpoint vs the reference"
  pass "nockpt: --resume with no checkpoint starts over (noted) and gives the reference artifact"
}

# ---------------------------------------------------------------------------------------
# 5. Shards and merge.
mode_shards() {
  make_dir shards
  local i n counts=()
  for i in 0 1; do
    run shard$i build "$CONFIG" -o "$D/shard$i.h5" --shard $i/2 --threads 2 --no-evaluation
    expect_rc shard$i 0 "build --shard $i/2"
    expect_grep shard$i err "(shard $i/2)" "build --shard $i/2"
    n=$(controllers_of shard$i)
    [ -n "$n" ] || fail "build --shard $i/2: no 'controllers ... total N' in its summary"
    counts+=("$n")
  done
  cmp -s "$D/shard0.h5" "$D/shard1.h5" && fail "shards 0/2 and 1/2 gave the same artifact"
  pass "shards: --shard 0/2 and 1/2 build (${counts[0]} and ${counts[1]} controllers)"

  run merge merge "$D/shard0.h5" "$D/shard1.h5" -o "$D/merged.h5"
  expect_rc merge 0 "epc merge of the two shards"
  local m
  m=$(sed -n "s/.*database 'outer_loop', \([0-9][0-9]*\) controllers from 2 inputs.*/\1/p" \
    "$D/merge.out")
  if [ -z "$m" ]; then
    show "$D/merge.out"
    fail "merge: stdout reports no controller count"
  fi
  for n in "${counts[@]}"; do
    [ "$m" -ge "$n" ] || fail "merge: $m controllers, fewer than a shard's $n"
  done
  pass "merge: $m controllers, >= each shard's (${counts[0]}, ${counts[1]})"

  # The merged file loads: merging it with itself succeeds and deduplicates to the same count.
  run self merge "$D/merged.h5" "$D/merged.h5" -o "$D/self.h5"
  expect_rc self 0 "epc merge of the merged artifact with itself"
  local s
  s=$(sed -n "s/.*database 'outer_loop', \([0-9][0-9]*\) controllers from 2 inputs.*/\1/p" \
    "$D/self.out")
  [ "$s" = "$m" ] || fail "merge with itself: $s controllers, expected the merged file's $m"
  pass "merge: the merged artifact loads; merged with itself it keeps its $m controllers"

  # Bad --shard strings: rejected before anything is built, naming --shard.
  local bad k=0
  for bad in 2/2 a/b 1 1/0 -1/2 0/2x; do
    k=$((k + 1))
    run badshard$k build "$CONFIG" -o "$D/badshard$k.h5" "--shard=$bad" -q
    if [ "$RC" -eq 0 ]; then fail "--shard '$bad' accepted (exit 0)"; fi
    expect_grep badshard$k err "--shard" "--shard '$bad'"
    [ -e "$D/badshard$k.h5" ] && fail "--shard '$bad': an artifact was written"
  done
  pass "shards: bad --shard strings (2/2 a/b 1 1/0 -1/2 0/2x) fail naming --shard"

  # Merging with a non-artifact fails naming it, and writes nothing.
  echo "not an artifact" >"$D/notes.txt"
  run badmerge merge "$D/shard0.h5" "$D/notes.txt" -o "$D/badmerge.h5"
  [ "$RC" -eq 0 ] && fail "merge with a text file succeeded"
  expect_grep badmerge err "notes.txt" "merge with a text file"
  local f
  for f in "$D"/badmerge.h5*; do
    [ -e "$f" ] && fail "merge with a text file: $f was written"
  done
  pass "merge: a non-artifact input fails (exit $RC) naming it; no output written"
}

# ---------------------------------------------------------------------------------------
# 6-8. Config errors, help texts, the default summary.

# config_error TAG CONFIG FILE KEY: epc build CONFIG exits 2, stderr names FILE:LINE: (LINE =
# the line of the first "KEY:" in FILE, or $LINE if set) and 'KEY'; nothing written.
config_error() {
  local tag=$1 config=$2 file=$3 key=$4 line
  line=${LINE:-$(grep -n -m1 -E "^[ -]*${key##*.}:" "$file" | cut -d: -f1)}
  [ -n "$line" ] || fail "$tag: fixture $file has no '$key:' line"
  run $tag build "$config" -o "$D/$tag.h5"
  expect_rc $tag 2 "$tag"
  expect_grep $tag err "$file:$line:" "$tag"
  expect_grep $tag err "'$key'" "$tag"
  local f
  for f in "$D/$tag".h5*; do
    [ -e "$f" ] && fail "$tag: $f was written despite the config error"
  done
  pass "$tag: exit 2, '$file:$line:' and key '$key' named, nothing written"
}

mode_errors() {
  make_dir errors
  local prob=$SRC/datasets/problems/outer_loop.yaml
  local expl=$SRC/datasets/explorations/ci_small.yaml
  local bad

  # 6. Unknown keys, in a problem file and in an exploration file.
  bad=$D/problem_unknown.yaml
  sed -e 's/^horizon:.*/&\nhorizn: 3/' "$prob" >"$bad"
  write_config "$D/c_problem_unknown.yaml" "$bad" "$expl"
  config_error problem_unknown_key "$D/c_problem_unknown.yaml" "$bad" horizn

  bad=$D/exploration_unknown.yaml
  sed -e 's/^trajectories:/trajectoriez:/' "$expl" >"$bad"
  write_config "$D/c_exploration_unknown.yaml" "$prob" "$bad"
  config_error exploration_unknown_key "$D/c_exploration_unknown.yaml" "$bad" trajectoriez

  # Unknown key in the top-level config itself.
  bad=$D/c_top_unknown.yaml
  write_config "$bad" "$prob" "$expl"
  echo "evalution: x" >>"$bad"
  config_error top_unknown_key "$bad" "$bad" evalution

  # Wrong types.
  bad=$D/problem_type.yaml
  sed -e 's/^horizon:.*/horizon: ten/' "$prob" >"$bad"
  write_config "$D/c_problem_type.yaml" "$bad" "$expl"
  config_error problem_wrong_type "$D/c_problem_type.yaml" "$bad" horizon

  bad=$D/exploration_type.yaml
  sed -e 's/^max_controllers_per_table:.*/max_controllers_per_table: [1, 2]/' "$expl" >"$bad"
  write_config "$D/c_exploration_type.yaml" "$prob" "$bad"
  config_error exploration_wrong_type "$D/c_exploration_type.yaml" "$bad" max_controllers_per_table

  # Out of range: a family with count 0.
  bad=$D/exploration_range.yaml
  sed -e '0,/^\(  *count:\).*/s//\1 0/' "$expl" >"$bad"
  grep -q '^ *count: 0$' "$bad" || fail "could not write the count: 0 fixture"
  write_config "$D/c_exploration_range.yaml" "$prob" "$bad"
  config_error family_count_zero "$D/c_exploration_range.yaml" "$bad" "trajectories[0].count"

  # A missing config file, and a config naming a missing problem file.
  run missing build "$D/no_such_config.yaml" -o "$D/missing.h5"
  [ "$RC" -eq 0 ] && fail "build of a missing config succeeded"
  expect_grep missing err "no_such_config.yaml" "build of a missing config"
  [ -e "$D/missing.h5" ] && fail "build of a missing config wrote an artifact"
  write_config "$D/c_missing_problem.yaml" "$D/no_such_problem.yaml" "$expl"
  run missing_problem build "$D/c_missing_problem.yaml" -o "$D/missing_problem.h5"
  expect_rc missing_problem 2 "config naming a missing problem file"
  expect_grep missing_problem err "$D/no_such_problem.yaml" "config naming a missing problem file"
  [ -e "$D/missing_problem.h5" ] && fail "config naming a missing problem file wrote an artifact"
  pass "config: a missing config (exit $RC) and a missing problem file (exit 2) are named"

  # 7. Help texts.
  run help --help
  expect_rc help 0 "epc --help"
  for w in build merge simulate --version; do expect_grep help out "$w" "epc --help"; done
  run build_help build --help
  expect_rc build_help 0 "epc build --help"
  for w in --output --threads --seed --shard --resume --checkpoint --checkpoint-interval \
    --name --no-evaluation --quiet; do
    expect_grep build_help out "$w" "epc build --help"
  done
  run merge_help merge --help
  expect_rc merge_help 0 "epc merge --help"
  for w in --output --max-per-table; do expect_grep merge_help out "$w" "epc merge --help"; done
  run simulate_help simulate --help
  expect_rc simulate_help 0 "epc simulate --help"
  # (only options that have been stable: the simulate command is still growing)
  for w in "Options:" --trajectory --seed; do
    expect_grep simulate_help out "$w" "epc simulate --help"
  done
  pass "help: epc, build, merge and simulate --help exit 0 and list their options"

  # 8. The default build's summary, with evaluation; plain progress lines off a terminal.
  run summary build "$CONFIG" -o "$D/summary.h5"
  expect_rc summary 0 "default build of ci_small"
  local w
  for w in "wrote $D/summary.h5" "controllers" "epc evaluation:" "coverage" "fallback calls" \
    "candidates per hit"; do
    expect_grep summary out "$w" "default build summary"
  done
  expect_grep summary err "120/120 trajectories" "default build progress"
  if grep -q $'\r' "$D/summary.err" "$D/summary.out"; then
    fail "default build: carriage returns in the output although it is not a terminal"
  fi
  [ -e "$D/summary.h5.checkpoint" ] && fail "default build: checkpoint left after success"
  pass "summary: coverage, fallback calls, candidates per hit, controllers; plain progress lines"
}

# ---------------------------------------------------------------------------------------
# 5. --add-references: a user's logs explored after the config's families.
# coverage_of NAME: the percentage of the first run line of `epc report`'s stdout in $D/NAME.out.
coverage_of() {
  sed -n 's/.* coverage \([0-9.]*\)%.*/\1/p' "$D/$1.out" | head -n 1
}

# stat_of ARTIFACT NAME: the value of statistic NAME of database outer_loop (h5dump; the
# names are NUL-padded).
stat_of() {
  local g=/databases/outer_loop/statistics
  paste -d' ' \
    <(h5dump -y -w0 -d $g/names "$1" | sed -n '/DATA {/,/}/p' | sed '1d;$d' | tr ',' '\n' |
      sed 's/^ *"\([^"\\]*\).*/\1/;/^ *$/d') \
    <(h5dump -y -w0 -d $g/values "$1" | sed -n '/DATA {/,/}/p' | sed '1d;$d' | tr ',' '\n' |
      sed 's/^ *//;/^ *$/d') | awk -v k="$2" '$1 == k { print $2 }'
}

mode_references() {
  make_dir references
  local logs=$SRC/datasets/trajectories
  run plain build "$CONFIG" -o "$D/plain.h5" --threads 2 --no-evaluation -q
  expect_rc plain 0 "build without --add-references"
  run ref1 build "$CONFIG" -o "$D/ref1.h5" --threads 1 --no-evaluation --add-references "$logs/"
  expect_rc ref1 0 "build --add-references $logs/ --threads 1"
  run ref2 build "$CONFIG" -o "$D/ref2.h5" --threads 2 --no-evaluation -q --add-references "$logs/"
  expect_rc ref2 0 "build --add-references $logs/ --threads 2"
  same "$D/ref1.h5" "$D/ref2.h5" "--add-references (--threads 1 vs --threads 2)"
  cmp -s "$D/plain.h5" "$D/ref1.h5" && fail "--add-references: the same artifact as without"
  # Two committed logs: two more trajectories than the plain build, and the recorded count.
  local n0 n1
  n0=$(sed -n 's/.*: \([0-9]*\) trajectories (shard.*/\1/p' "$D/ref1.err")
  run plainv build "$CONFIG" -o "$D/plainv.h5" --threads 2 --no-evaluation
  expect_rc plainv 0 "build without --add-references (summary)"
  n1=$(sed -n 's/.*: \([0-9]*\) trajectories (shard.*/\1/p' "$D/plainv.err")
  [ -n "$n0" ] && [ -n "$n1" ] && [ "$n0" -eq $((n1 + 2)) ] ||
    fail "--add-references of 2 logs: $n0 trajectories, expected $n1 + 2"
  local added
  added=$(stat_of "$D/ref1.h5" exploration.added_references)
  [ "$added" = 2 ] ||
    fail "--add-references of 2 logs: statistic exploration.added_references is '$added'"
  pass "references: --add-references DIR is thread-independent, changes the artifact, 2 logs"

  # A fast log the families cover badly is covered better once it is explored.
  python3 - "$D/fast.csv" <<'PY'
import math, sys
with open(sys.argv[1], "w") as f:
    f.write("t,px,py,pz\n")
    for k in range(1201):
        t = k * 0.01
        f.write(f"{t:.2f},{2.5 * math.cos(2 * t):.5f},{2.5 * math.sin(2 * t):.5f},1.5\n")
PY
  run fastdb build "$CONFIG" -o "$D/fast.h5" --threads 2 --no-evaluation -q \
    --add-references "$D/fast.csv"
  expect_rc fastdb 0 "build --add-references fast.csv"
  local without with
  run rep_without report "$D/plain.h5" --eval "$D/fast.csv" -o "$D/rep_without" --no-figures \
    --threads 2
  expect_rc rep_without 0 "epc report of the fast log, without it explored"
  run rep_with report "$D/fast.h5" --eval "$D/fast.csv" -o "$D/rep_with" --no-figures --threads 2
  expect_rc rep_with 0 "epc report of the fast log, with it explored"
  without=$(coverage_of rep_without)
  with=$(coverage_of rep_with)
  python3 -c "import sys; sys.exit(not (float('$with') > float('$without') + 5))" ||
    fail "--add-references: fast log coverage $with% with it, $without% without"
  # A log the families already cover well is covered no worse.
  run rep_w100 report "$D/ref1.h5" --eval "$logs/synthetic_flight_100hz.csv" -o "$D/rep_w100" \
    --no-figures --threads 2
  run rep_o100 report "$D/plain.h5" --eval "$logs/synthetic_flight_100hz.csv" -o "$D/rep_o100" \
    --no-figures --threads 2
  local w100 o100
  w100=$(coverage_of rep_w100)
  o100=$(coverage_of rep_o100)
  python3 -c "import sys; sys.exit(not (float('$w100') >= float('$o100')))" ||
    fail "--add-references: committed log coverage $w100% with it, $o100% without"
  pass "references: fast log $without% -> $with%, committed log $o100% -> $w100%"

  # Bad inputs: rc 2 naming the file, before any flight, nothing written.
  mkdir -p "$D/empty"
  mkfifo "$D/fifo.csv"
  printf 't,x,y,z\n0,1,2,3\n' >"$D/malformed.csv"
  local bad name
  for bad in "$D/missing.csv" "$D/empty" "$D/fifo.csv" "$D/malformed.csv"; do
    name=$(basename "$bad" .csv)
    run bad_$name build "$CONFIG" -o "$D/bad_$name.h5" --no-evaluation --add-references "$bad"
    expect_rc bad_$name 2 "--add-references $bad"
    expect_grep bad_$name err "$bad" "--add-references $bad"
    [ -e "$D/bad_$name.h5" ] && fail "--add-references $bad: an artifact was written"
    [ -e "$D/bad_$name.h5.checkpoint" ] && fail "--add-references $bad: a checkpoint was left"
  done
  run bad_out build "$CONFIG" -o "$D/fast.csv" --no-evaluation --add-references "$D/fast.csv"
  expect_rc bad_out 2 "--add-references with the log as the output"
  expect_grep bad_out err "$D/fast.csv" "--add-references with the log as the output"
  pass "references: missing, empty folder, FIFO, malformed CSV and log-as-output refused (rc 2)"

  # The logs are inputs of the build's digest: a checkpoint of the build without them is
  # refused by --resume with them (exit 2, naming it) and left alone.
  interrupt_with_retry INT resume_refs
  [ -f "$CKPT" ] || fail "resume_refs: no checkpoint after SIGINT"
  run resume_refs build "$ICONFIG" -o "$OUT" --threads 1 --resume --no-evaluation -q \
    --add-references "$logs/"
  expect_rc resume_refs 2 "--resume --add-references with a checkpoint of the build without"
  expect_grep resume_refs err "$CKPT" "--resume --add-references with another build's checkpoint"
  [ -f "$CKPT" ] || fail "resume_refs: the refused checkpoint was removed"
  [ -e "$OUT" ] && fail "resume_refs: an artifact was written despite the refused checkpoint"
  pass "references: --resume refuses a checkpoint written without the logs"

  # The held-out coverage with its bootstrap interval, in the summary and in the artifact.
  run eval build "$CONFIG" -o "$D/eval.h5" --threads 2
  expect_rc eval 0 "build with the held-out evaluation"
  expect_grep eval out "(95% CI " "build summary"
  expect_grep eval out "bootstrap over 5 trajectories" "build summary"
  local c lo hi
  c=$(stat_of "$D/eval.h5" evaluation.coverage)
  lo=$(stat_of "$D/eval.h5" evaluation.coverage_ci_low)
  hi=$(stat_of "$D/eval.h5" evaluation.coverage_ci_high)
  python3 -c "import sys; sys.exit(not (0 < float('$lo') <= float('$c') <= float('$hi') <= 1))" ||
    fail "evaluation statistics: coverage '$c' not within its interval '$lo'-'$hi'"
  run eval_valid validate "$D/eval.h5"
  expect_rc eval_valid 0 "epc validate of the artifact written again with the evaluation"
  pass "evaluation: coverage $c within its 95% interval $lo-$hi, stored in the artifact"
}

# ---------------------------------------------------------------------------------------
# Growing a database (--from): only the new logs are flown, byte-identically across thread
# counts; every entry of the grown database is kept first and unchanged, so the grown one
# answers every tick the old one did; it covers the new log; wrong inputs are refused.
mode_grow() {
  make_dir grow
  run plain build "$CONFIG" -o "$D/plain.h5" --threads 2 --no-evaluation -q
  expect_rc plain 0 "the build to grow"
  /usr/bin/python3 - "$D/fast.csv" <<'PY'
import math, sys
with open(sys.argv[1], "w") as f:
    f.write("t,px,py,pz\n")
    for k in range(1201):
        t = k * 0.01
        f.write(f"{t:.2f},{2.5 * math.cos(2 * t):.5f},{2.5 * math.sin(2 * t):.5f},1.5\n")
PY
  run g1 build "$CONFIG" --from "$D/plain.h5" --add-references "$D/fast.csv" -o "$D/g1.h5" \
    --threads 1 --no-evaluation
  expect_rc g1 0 "build --from --add-references (--threads 1)"
  run g2 build "$CONFIG" --from "$D/plain.h5" --add-references "$D/fast.csv" -o "$D/g2.h5" \
    --threads 2 --no-evaluation -q
  expect_rc g2 0 "build --from --add-references (--threads 2)"
  same "$D/g1.h5" "$D/g2.h5" "--from (--threads 1 vs --threads 2)"
  expect_grep g1 err ": 1 trajectories (shard 0/1)" "--from flies the added log only"
  expect_grep g1 out "grown from          $D/plain.h5" "--from in the summary"
  /usr/bin/python3 - "$D/plain.h5" "$D/g1.h5" <<'PY' || fail "--from: the grown database lost or changed an entry of the old one"
import sys
import h5py
import numpy as np
old, new = (h5py.File(p, "r")["databases/outer_loop/tables"] for p in sys.argv[1:3])
grew = False
for t in old:
    a, b = old[t], new[t]
    e = a["active_offsets"].shape[0] - 1
    assert b["active_offsets"].shape[0] - 1 >= e, f"table {t}: fewer entries"
    grew |= b["active_offsets"].shape[0] - 1 > e
    n_rows = a["active_offsets"][e]
    n_mat = a["matrix_offsets"][e]
    assert np.array_equal(a["active_offsets"][:], b["active_offsets"][: e + 1]), t
    assert np.array_equal(a["active_rows"][:], b["active_rows"][:n_rows]), t
    assert np.array_equal(a["matrix_offsets"][:], b["matrix_offsets"][: e + 1]), t
    assert np.array_equal(a["matrices"][:], b["matrices"][:n_mat]), t
    assert np.array_equal(a["witness_theta"][:], b["witness_theta"][:e]), t
    per = 2 if a["mirror"].shape[0] else 1
    assert np.all(b["visits"][: per * e] >= a["visits"][:]), f"table {t}: visits fell"
assert grew, "no table grew"
PY
  local kept
  kept=$(stat_of "$D/g1.h5" exploration.grown_from_entries)
  [ -n "$kept" ] || fail "--from: no statistic exploration.grown_from_entries"
  # What the old database answered, the grown one answers (the same entries, first), and
  # the new log much better.
  run rep_old report "$D/plain.h5" --eval "$D/fast.csv" -o "$D/rep_old" --no-figures --threads 2
  expect_rc rep_old 0 "epc report of the fast log under the old database"
  run rep_new report "$D/g1.h5" --eval "$D/fast.csv" -o "$D/rep_new" --no-figures --threads 2
  expect_rc rep_new 0 "epc report of the fast log under the grown database"
  local before after
  before=$(coverage_of rep_old)
  after=$(coverage_of rep_new)
  /usr/bin/python3 -c "import sys; sys.exit(not (float('$after') > float('$before') + 5))" ||
    fail "--from: fast log coverage $after% grown, $before% before"
  run hold_old report "$D/plain.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" \
    -o "$D/hold_old" --no-figures --threads 2
  run hold_new report "$D/g1.h5" --eval "$SRC/datasets/evaluation/ci_small.yaml" \
    -o "$D/hold_new" --no-figures --threads 2
  /usr/bin/python3 - "$D/hold_old/report.json" "$D/hold_new/report.json" <<'PY' ||
import json, sys
old, new = (json.load(open(p)) for p in sys.argv[1:3])
for a, b in zip(old["trajectories"], new["trajectories"]):
    assert b["coverage"] >= a["coverage"], (a["name"], a["coverage"], b["coverage"])
PY
    fail "--from: a held-out trajectory is covered worse by the grown database"
  pass "grow: --from is thread-independent, keeps every entry, fast log $before% -> $after%"

  # Refused before anything is flown (rc 2, naming what is wrong), nothing written.
  run nothing build "$CONFIG" --from "$D/plain.h5" -o "$D/nothing.h5" --no-evaluation
  expect_rc nothing 2 "--from without new logs"
  expect_grep nothing err "nothing new to fly" "--from without new logs"
  write_config "$D/other.yaml" "$SRC/datasets/problems/outer_loop_unbounded_velocity.yaml" \
    "$SRC/datasets/explorations/ci_small.yaml"
  run other build "$D/other.yaml" --from "$D/plain.h5" --add-references "$D/fast.csv" \
    -o "$D/other.h5" --no-evaluation
  expect_rc other 2 "--from a database of another problem"
  expect_grep other err "another vehicle or problem" "--from a database of another problem"
  run same_out build "$CONFIG" --from "$D/plain.h5" --add-references "$D/fast.csv" \
    -o "$D/plain.h5" --no-evaluation
  expect_rc same_out 2 "--from the output itself"
  run named build "$CONFIG" --from "$D/plain.h5" --add-references "$D/fast.csv" --name other \
    -o "$D/named.h5" --no-evaluation
  expect_rc named 2 "--from with a --name the artifact does not hold"
  expect_grep named err "no database named 'other'" "--from with another --name"
  local f
  for f in nothing other named; do
    [ -e "$D/$f.h5" ] && fail "--from refused ($f) but wrote an artifact"
  done
  pass "grow: no new logs, another problem, the output as input, a missing name refused (rc 2)"
}

# ---------------------------------------------------------------------------------------
# Cluster builds: `mpirun -np K epc build` writes the bytes of `epc build --threads 1`
# whatever K and --threads; a rank killed mid-build ends the job with the last checkpoint,
# which a single process resumes to the same bytes, and a single process's checkpoint
# resumes under MPI.
# run_raw NAME COMMAND...: like run, for a command that is not epc itself (mpirun).
run_raw() {
  local name=$1
  shift
  "$@" >"$W/$name.out" 2>"$W/$name.err"
  RC=$?
}

mode_mpi() {
  make_dir mpi
  command -v mpirun >/dev/null || fail "mpirun not found (scripts/setup.sh installs openmpi-bin)"
  # Root runs (CI), and more ranks than cores.
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
  export OMPI_MCA_rmaps_base_oversubscribe=1
  reference
  local k
  for k in 2 3; do
    run_raw np$k timeout 300 mpirun --oversubscribe -np $k "$EPC" build "$CONFIG" -o "$D/np$k.h5" \
      --threads $((k - 1)) --seed 0 --no-evaluation
    expect_rc np$k 0 "mpirun -np $k epc build"
    same "$D/ref.h5" "$D/np$k.h5" "mpirun -np $k (--threads $((k - 1))) vs epc build --threads 1"
  done
  expect_grep np3 err "MPI job of 3 ranks" "the job's line"
  expect_grep np3 out "  ranks               rank 0 merged for" "per-rank figures in the summary"
  expect_grep np3 out "; 2: busy" "per-rank figures in the summary"
  pass "mpi: -np 2 and -np 3 builds are byte-identical to the one-thread build"

  # With a refinement and the evaluation: the restart flights, the validation replays, the
  # evaluation and its size curve are flown by the ranks too; the artifact carries the
  # figures of all of them, and the summary prints them alike.
  { cat "$SRC/datasets/explorations/ci_small.yaml"
    printf 'refinement:\n  validation: %s\n  target_coverage: 1.0\n  max_rounds: 2\n' \
      "$SRC/datasets/evaluation/ci_small.yaml"
    printf '  max_restarts: 20\n'; } >"$D/refine_exploration.yaml"
  write_config "$D/refine.yaml" "$SRC/datasets/problems/outer_loop.yaml" \
    "$D/refine_exploration.yaml"
  run refine1 build "$D/refine.yaml" -o "$D/refine1.h5" --threads 1
  expect_rc refine1 0 "a refining, evaluated build (--threads 1)"
  expect_grep refine1 err "restart points" "the refining build's restart flights"
  expect_grep refine1 out "coverage by size" "the evaluation's size curve"
  for k in 2 3; do
    run_raw refine$k timeout 300 mpirun --oversubscribe -np $k "$EPC" build "$D/refine.yaml" \
      -o "$D/refine$k.h5" --threads $((4 - k))
    expect_rc refine$k 0 "mpirun -np $k of a refining, evaluated build"
    same "$D/refine1.h5" "$D/refine$k.h5" "a refining, evaluated build under -np $k vs one thread"
    expect_grep refine$k out "  rank replays        " "the replays' traffic in the summary"
    # The figures printed from the ranks' summaries are those of the one-process build.
    local fig
    for fig in "validation coverage" "  coverage  " "candidates per hit" "tracking rms" \
      "worst trajectory"; do
      [ "$(grep -F -- "$fig" "$D/refine1.out" "$D/refine1.err" | sed 's/^[^:]*://')" = \
        "$(grep -F -- "$fig" "$D/refine$k.out" "$D/refine$k.err" | sed 's/^[^:]*://')" ] ||
        fail "-np $k prints other '$fig' figures than one process"
    done
  done
  pass "mpi: a refining, evaluated build (replays and restart flights on the ranks) is byte-identical under -np 2 and -np 3"
}

# MPI jobs that fail or resume (a mode of its own: under the sanitizers the two halves of the
# MPI checks each take minutes, and CTest runs them side by side).
mode_mpi_faults() {
  make_dir mpi_faults
  command -v mpirun >/dev/null || fail "mpirun not found (scripts/setup.sh installs openmpi-bin)"
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
  export OMPI_MCA_rmaps_base_oversubscribe=1
  # A worker rank killed: the job fails, the last checkpoint remains, a single process
  # resumes it to the uninterrupted bytes.
  long_config
  local dir=$D/kill
  mkdir -p "$dir"
  OUT=$dir/out.h5
  CKPT=$OUT.checkpoint
  timeout 300 mpirun --oversubscribe -np 3 "$EPC" build "$LONG_CONFIG" -o "$OUT" --threads 1 \
    --checkpoint-interval 0.05 --no-evaluation >"$dir/build.out" 2>"$dir/build.err" &
  local job=$! n=0 victim=""
  while [ -z "$victim" ] || [ ! -e "$CKPT" ]; do
    kill -0 "$job" 2>/dev/null || break
    n=$((n + 1))
    [ $n -gt 6000 ] && { kill -9 "$job"; fail "mpi kill: no checkpoint after 120 s"; }
    if [ -z "$victim" ]; then
      local p
      for p in $(pgrep -f "build $LONG_CONFIG -o $OUT"); do
        tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx 'OMPI_COMM_WORLD_RANK=1' &&
          victim=$p
      done
    fi
    sleep 0.02
  done
  [ -n "$victim" ] || fail "mpi kill: rank 1 was not found before the job ended"
  kill -9 "$victim" 2>/dev/null || fail "mpi kill: the job ended before rank 1 could be killed"
  wait "$job"
  local rc=$?
  [ $rc -ne 0 ] || fail "mpi kill: the job exited 0 with rank 1 killed"
  [ -e "$OUT" ] && fail "mpi kill: an artifact was written by the failed job"
  [ -f "$CKPT" ] || fail "mpi kill: no checkpoint left"
  # epc's own error: the rank that is gone, and how to continue.
  local want
  for want in "epc build: rank 1 of 3 stopped answering: it died or was killed" \
    "continue with --resume"; do
    grep -qF -- "$want" "$dir/build.err" ||
      { show "$dir/build.err"; fail "mpi kill: epc's error does not say '$want'"; }
  done
  cp "$CKPT" "$dir/kept.checkpoint"
  REF=$LONG_REF
  ICONFIG=$LONG_CONFIG
  resume_and_compare kill 2
  # The same checkpoint resumed by two ranks: the same bytes too.
  rm -f "$OUT"
  cp "$dir/kept.checkpoint" "$CKPT"
  run_raw kill_mpi timeout 300 mpirun --oversubscribe -np 2 "$EPC" build "$LONG_CONFIG" -o "$OUT" \
    --threads 2 --resume --no-evaluation
  expect_rc kill_mpi 0 "mpirun -np 2 epc build --resume after the kill"
  expect_grep kill_mpi err "resuming at trajectory" "--resume under MPI after the kill"
  same "$LONG_REF" "$OUT" "the killed job's checkpoint resumed by two ranks"
  pass "mpi: a killed rank ends the job (exit $rc) naming it; one process and two ranks resume it to the same bytes"

  # A signal to one worker rank alone: the job stops with rank 0's checkpoint, naming it.
  dir=$D/term1
  mkdir -p "$dir"
  OUT=$dir/out.h5
  CKPT=$OUT.checkpoint
  timeout 300 mpirun --oversubscribe -np 3 "$EPC" build "$LONG_CONFIG" -o "$OUT" --threads 1 \
    --checkpoint-interval 0.05 --no-evaluation >"$dir/build.out" 2>"$dir/build.err" &
  job=$!
  n=0
  victim=""
  while [ -z "$victim" ] || [ ! -e "$CKPT" ]; do
    kill -0 "$job" 2>/dev/null || break
    n=$((n + 1))
    [ $n -gt 6000 ] && { kill -9 "$job"; fail "mpi term: no checkpoint after 120 s"; }
    if [ -z "$victim" ]; then
      for p in $(pgrep -f "build $LONG_CONFIG -o $OUT"); do
        tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx 'OMPI_COMM_WORLD_RANK=2' &&
          victim=$p
      done
    fi
    sleep 0.02
  done
  [ -n "$victim" ] || fail "mpi term: rank 2 was not found before the job ended"
  kill -TERM "$victim" 2>/dev/null || fail "mpi term: the job ended before rank 2 was signalled"
  wait "$job"
  rc=$?
  [ $rc -ne 0 ] || fail "mpi term: the job exited 0 with rank 2 interrupted"
  [ -e "$OUT" ] && fail "mpi term: an artifact was written by the interrupted job"
  [ -f "$CKPT" ] || fail "mpi term: no checkpoint left"
  grep -qF "epc build: rank 2 of 3 was interrupted" "$dir/build.err" ||
    { show "$dir/build.err"; fail "mpi term: epc's error does not name rank 2"; }
  grep -qF "continue with --resume" "$dir/build.err" ||
    { show "$dir/build.err"; fail "mpi term: epc's error does not say how to continue"; }
  pass "mpi: a signal to one rank stops the job naming it (exit $rc), with its checkpoint"

  # A single process interrupted, resumed under MPI.
  interrupt INT single "$LONG_CONFIG" || fail "single: the build finished before SIGINT"
  run_raw resume_mpi timeout 300 mpirun --oversubscribe -np 3 "$EPC" build "$LONG_CONFIG" -o "$OUT" \
    --threads 1 --resume --no-evaluation
  expect_rc resume_mpi 0 "mpirun -np 3 epc build --resume"
  expect_grep resume_mpi err "resuming at trajectory" "--resume under MPI"
  same "$LONG_REF" "$OUT" "a one-process checkpoint resumed under MPI"
  pass "mpi: a one-process checkpoint resumed by three ranks gives the same bytes"

  run_raw shard timeout 120 mpirun --oversubscribe -np 2 "$EPC" build "$CONFIG" -o "$D/shard.h5" \
    --shard 0/2 --no-evaluation
  expect_rc shard 2 "--shard under MPI"
  expect_grep shard err "the ranks already split the trajectories" "--shard under MPI"
  [ -e "$D/shard.h5" ] && fail "--shard under MPI wrote an artifact"
  pass "mpi: --shard in an MPI job refused (rc 2)"
}

for mode in "${MODES[@]}"; do
  case $mode in
    determinism) mode_determinism ;;
    interrupt) mode_interrupt ;;
    shards) mode_shards ;;
    errors) mode_errors ;;
    references) mode_references ;;
    grow) mode_grow ;;
    mpi) mode_mpi ;;
    mpi_faults) mode_mpi_faults ;;
    all)
      rm -rf "$WORK"
      mode_determinism
      mode_interrupt
      mode_shards
      mode_errors
      mode_references
      mode_grow
      mode_mpi
      mode_mpi_faults
      ;;
    *) fail "unknown mode '$mode'" ;;
  esac
done
echo "all checks passed (${MODES[*]})"
