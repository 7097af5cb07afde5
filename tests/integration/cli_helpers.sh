# Shared helpers of the CLI integration scripts. run and the expect_* helpers use EPC (the epc
# binary) and W (the folder the streams go to), read when they are called.
pass() { echo "PASS: $*"; }
fail() {
  echo "FAIL: $*"
  exit 1
}
show() { [ -f "$1" ] && sed -e 's/^/    | /' "$1" | tail -n 30; }
# run NAME ARGS...: epc with stdout/stderr in $W/NAME.out/.err; RC is its exit code.
run() {
  local name=$1
  shift
  "$EPC" "$@" >"$W/$name.out" 2>"$W/$name.err"
  RC=$?
}
expect_rc() {
  if [ "$RC" -ne "$2" ]; then
    show "$W/$1.out"
    show "$W/$1.err"
    fail "$3: exit code $RC, expected $2"
  fi
}
expect_err() {
  grep -qF -- "$2" "$W/$1.err" || {
    show "$W/$1.err"
    fail "$3: stderr does not name '$2'"
  }
}
no_output() {
  for f in "$@"; do
    [ -e "$f" ] && fail "a failed run left $f behind"
  done
  return 0
}
# less_than A B: exit 0 when A < B (floating point).
less_than() { /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') < float('$2') else 1)"; }
