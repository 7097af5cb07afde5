# Sourced by the build scripts. configure DIR [CMAKE ARGS...] configures build tree DIR from
# the repository root with Ninja, which keeps both cores busy across targets (the libraries
# compile in unity batches); a tree configured before with another generator keeps it.
configure() {
  local dir="$1"
  shift
  local generator=()
  if [ ! -f "$dir/CMakeCache.txt" ] && command -v ninja >/dev/null 2>&1; then
    generator=(-G Ninja)
  fi
  cmake -S . -B "$dir" "${generator[@]}" "$@"
}
