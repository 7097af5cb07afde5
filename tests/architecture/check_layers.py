#!/usr/bin/env python3
"""Fails on an include that points from a lower layer to a higher one in compiler/ or runtime/.

The layers are those of docs/architecture.md. Every source and header file belongs to one
module (its folder, or for the files at the top of compiler/src and compiler/include/epc/compiler
the module named in COMPILER_ROOT_FILES); every module to one layer. A file may include its own
module and modules of lower layers; modules of one layer are independent of each other. Both the
public headers ("epc/...") and the private ones (relative to the file or to compiler/src) count.

    check_layers.py SOURCE_DIR     (exit 0: every include points down; 1: the wrong ones listed)
"""
import os
import re
import sys

# Lower number = lower layer. The runtime lies below the whole compiler.
RUNTIME_LAYERS = {
    "types": 0,
    "qp": 1,
    "dynamics": 1,
    "mpc": 2,
    "control": 3,
    "robust": 4,
    "learn": 4,
    "db": 5,
    "formers": 6,
    "flight": 7,
    "io": 8,
    "snapshot": 9,
    "examples": 10,
}
# Runtime files whose module is not their folder, by path below include/epc or src without the
# extension: the tick former forms a tick's parameters and queries the database with them, so
# it sits above db although its folder, control/, holds the laws db is built from.
RUNTIME_FILE_MODULES = {
    "control/tick_former": "formers",
}
COMPILER_LAYERS = {
    "config": 10,
    "trajectory": 11,
    "solvers": 11,
    "sim": 12,
    "control": 13,
    "explore": 14,
    "report": 15,
    "validate": 15,
    "experiment": 15,
    "export": 15,
    "tune": 15,
    "build": 15,
    "simulate": 15,
    "mission": 15,
    "cli": 16,
}
# The files at the top of compiler/src and compiler/include/epc/compiler, by stem.
COMPILER_ROOT_FILES = {
    "config": "config",
    "config_error": "config",
    "yaml_reader": "config",
    "feedforward_yaml": "config",
    "actuators": "config",
    "json": "config",
    "random_stream": "config",
    "timestamp": "config",
    "trajectory": "trajectory",
    "trajectory_csv": "trajectory",
    "trajectory_family": "trajectory",
    "trajectory_polynomial": "trajectory",
    "trajectory_recorded": "trajectory",
    "trajectory_smoothing": "trajectory",
    "trajectory_stochastic": "trajectory",
    "trajectory_window": "trajectory",
    "trajectory_yaml": "trajectory",
    "ipopt_qp": "solvers",
    "ipopt_status": "solvers",
    "closed_loop": "control",
}
SUFFIXES = (".hpp", ".cpp", ".h", ".c", ".hpp.in", ".cpp.in")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')


def module_of(source, path):
    """("runtime" | "compiler", module) of a file under `source`, or None outside both."""
    rel = os.path.relpath(path, source).replace(os.sep, "/")
    parts = rel.split("/")
    if parts[0] == "runtime":
        if parts[1] in ("io", "snapshot", "examples"):
            return ("runtime", parts[1])
        if parts[1] == "include" and len(parts) > 3:
            parts = parts[3:]  # runtime/include/epc/<module>/...
        elif parts[1] == "src" and len(parts) > 2:
            parts = parts[2:]
        else:
            return None
        if len(parts) == 1:
            return ("runtime", os.path.splitext(parts[0])[0])
        stem = "/".join(parts)[: -len(os.path.splitext(parts[-1])[1]) or None]
        return ("runtime", RUNTIME_FILE_MODULES.get(stem, parts[0]))
    if parts[0] == "compiler":
        if parts[1] == "include" and len(parts) > 4:
            parts = parts[4:]  # compiler/include/epc/compiler/...
        elif parts[1] == "src" and len(parts) > 2:
            parts = parts[2:]
        else:
            return None
        if len(parts) == 1:
            stem = parts[0].split(".")[0]
            if stem not in COMPILER_ROOT_FILES:
                raise SystemExit(f"{rel}: a file at the top of the compiler with no module; "
                                 "add it to COMPILER_ROOT_FILES (tests/architecture)")
            return ("compiler", COMPILER_ROOT_FILES[stem])
        return ("compiler", parts[0])
    return None


def resolve(source, path, name):
    """The file an include names: a public header, a header next to the file, or a private
    header of compiler/src. None for one outside the tree (a third-party header)."""
    if name.startswith("epc/compiler/"):
        return os.path.join(source, "compiler", "include", name)
    if name.startswith("epc/"):
        top = name.split("/")[1]
        if top in ("io", "snapshot"):
            return os.path.join(source, "runtime", top, "include", name)
        return os.path.join(source, "runtime", "include", name)
    for base in (os.path.dirname(path), os.path.join(source, "compiler", "src")):
        candidate = os.path.normpath(os.path.join(base, name))
        if os.path.exists(candidate):
            return candidate
    return None


def layer(mod):
    side, name = mod
    table = RUNTIME_LAYERS if side == "runtime" else COMPILER_LAYERS
    if name not in table:
        raise SystemExit(f"module {side}/{name} has no layer: add it (tests/architecture) and "
                         "to docs/architecture.md")
    return table[name]


def check(source):
    wrong = []
    for top in ("compiler", "runtime"):
        for d, _, files in os.walk(os.path.join(source, top)):
            for f in sorted(files):
                if not f.endswith(SUFFIXES):
                    continue
                path = os.path.join(d, f)
                here = module_of(source, path)
                if here is None:
                    continue
                with open(path, encoding="utf-8", errors="replace") as text:
                    for number, line in enumerate(text, 1):
                        m = INCLUDE.match(line)
                        if not m:
                            continue
                        target = resolve(source, path, m.group(1))
                        there = module_of(source, target) if target else None
                        if there is None or there == here:
                            continue
                        if layer(there) >= layer(here):
                            rel = os.path.relpath(path, source)
                            kind = "the same layer" if layer(there) == layer(here) else "a higher layer"
                            wrong.append(f"{rel}:{number}: {here[0]}/{here[1]} includes "
                                         f"\"{m.group(1)}\" of {kind} ({there[0]}/{there[1]})")
    return wrong


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    wrong = check(sys.argv[1])
    for w in wrong:
        print(w)
    if wrong:
        print(f"{len(wrong)} include(s) against the layering of docs/architecture.md")
        return 1
    print("every include points down the layers of docs/architecture.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
