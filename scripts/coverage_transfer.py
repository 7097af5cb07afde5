#!/usr/bin/env python3
"""Does a build's coverage transfer? Builds a database and reports it on several evaluation sets.

  python3 scripts/coverage_transfer.py [CONFIG.yaml ...] [--out DIR] [--threads N]
                                       [--eval NAME=PATH ...] [--label NAME]

For each build config (default: datasets/configs/default.yaml) it runs `epc build CONFIG -o
DIR/NAME.h5 --threads N --no-evaluation`, then `epc report` of the artifact on
  heldout   datasets/evaluation/heldout.yaml (the build's own held-out set)
  transfer  datasets/evaluation/transfer.yaml (scripts/make_transfer_set.py)
  flights   /work/shared/data/flights/ (PX4 SITL logs, when the folder is there)
and any further --eval NAME=PATH, and prints one Markdown table row per config: coverage
and the least covered trajectory of each set, build time, controllers, artifact bytes and
the median query latency of the Markov strategy on the held-out replay (one thread). The
reports stay under DIR/NAME/ (report.json and tick logs). --no-build reports the artifacts
of an earlier run with the same --out and labels again (build time left blank).
"""
import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
EPC = os.path.join(ROOT, "build", "release", "compiler", "epc")
SETS = [("heldout", os.path.join(ROOT, "datasets", "evaluation", "heldout.yaml")),
        ("transfer", os.path.join(ROOT, "datasets", "evaluation", "transfer.yaml")),
        ("flights", "/work/shared/data/flights")]


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        sys.exit(f"coverage_transfer: {' '.join(cmd)} failed (exit {r.returncode}):\n{r.stdout}")
    return r.stdout


def short(name):
    """The trajectory's name without the folder of a CSV."""
    head, _, rest = name.partition(" ")
    return f"{head} {os.path.basename(rest)}" if rest else head


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", default=["datasets/configs/default.yaml"])
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "transfer"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--eval", action="append", default=[], metavar="NAME=PATH")
    ap.add_argument("--no-build", action="store_true",
                    help="report the artifacts DIR/NAME.h5 of an earlier run again")
    ap.add_argument("--label", action="append", default=[],
                    help="row name per config (default: the config's file name)")
    args = ap.parse_args()
    sets = [(n, p) for n, p in SETS if os.path.exists(p)]
    for e in args.eval:
        n, _, p = e.partition("=")
        if not p or not os.path.exists(p):
            sys.exit(f"coverage_transfer: --eval wants NAME=PATH of a set that exists, got '{e}'")
        sets.append((n, p))
    os.makedirs(args.out, exist_ok=True)
    header = ["config"]
    for n, _ in sets:
        header += [f"{n} coverage", f"{n} worst"]
    header += ["build [s]", "controllers", "artifact [bytes]", "query median [us]"]
    rows = []
    for i, cfg in enumerate(args.configs):
        label = args.label[i] if i < len(args.label) else os.path.splitext(os.path.basename(cfg))[0]
        db = os.path.join(args.out, label + ".h5")
        build_s = None
        if not args.no_build:
            t0 = time.monotonic()
            run([EPC, "build", cfg, "-o", db, "--threads", str(args.threads), "--no-evaluation",
                 "-q"])
            build_s = time.monotonic() - t0
        row = [label]
        controllers = median = None
        for n, p in sets:
            rep = os.path.join(args.out, label, n)
            os.makedirs(os.path.dirname(rep), exist_ok=True)
            # heldout on one thread: its latency figures are the ones reported
            threads = "1" if n == "heldout" else str(args.threads)
            run([EPC, "report", db, "--eval", p, "-o", rep, "--no-figures", "--threads", threads])
            with open(os.path.join(rep, "report.json")) as f:
                r = json.load(f)
            s = r["summary"]
            worst = min(r["trajectories"], key=lambda t: t["coverage"])
            row += [f"{100 * s['coverage']:.3f} %",
                    f"{100 * worst['coverage']:.2f} % ({short(worst['name'])})"]
            controllers = s["controllers"]
            if n == "heldout":
                median = s["query_latency_us"]["median"]
        row += ["" if build_s is None else f"{build_s:.1f}", str(controllers), str(os.path.getsize(db)),
                "" if median is None else f"{median:.3f}"]
        rows.append(row)
        print("| " + " | ".join(header) + " |", file=sys.stderr) if i == 0 else None
        print("| " + " | ".join(row) + " |", file=sys.stderr)
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
