#!/usr/bin/env python3
"""Times the Python module's query against the C++ runtime's on the same parameters.

    PYTHONPATH=build/release/python /usr/bin/python3 scripts/bench_python_query.py DB.h5
        [--ticks 100000] [--repeats 5] [--noise 0.05] [--truth build/release/tests/python/query_truth]

The parameters are recorded ticks of DB.h5 (the witness parameters of every table, then
copies with --noise (default 5 %) relative noise on r, c and uref, as tests/python/test_query.py makes them), tiled to
--ticks rows. Prints, per query, the fastest of --repeats passes (a fresh workspace state each
pass) of: the C++ loop (query_truth --passes: MpcParameters filled by memcpy, then
QueryWorkspace::query), Workspace.query_batch, the per-call loop ws.query(x, out) into a
preallocated command, and ws.query(x) returning a new array; and the overheads against C++.

With --instructions, each variant runs under `valgrind --tool=callgrind` on the first 2 000 and
on the first 12 000 rows, and the difference of the instruction totals over the 10 000 extra
queries is printed per query: a count that does not depend on what else the machine runs.
"""
import argparse
import os
import re
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "python"))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("database")
    p.add_argument("--ticks", type=int, default=100_000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--noise", type=float, default=0.05,
                   help="relative noise of the copies of the witness parameters")
    p.add_argument("--instructions", action="store_true",
                   help="instructions per query under callgrind instead of wall time")
    p.add_argument("--truth", default=str(ROOT / "build" / "release" / "tests" / "python"
                                          / "query_truth"))
    a = p.parse_args(argv)
    import epc

    os.environ.setdefault("EPC_SOURCE_DIR", str(ROOT))
    os.environ.setdefault("EPC_CLI", "")
    os.environ["EPC_QUERY_TRUTH"] = a.truth
    from conftest import cpp_queries, recorded_ticks

    db = epc.load(a.database)[0]
    base = recorded_ticks(db, copies=1, noise=a.noise, seed=1)
    X = np.ascontiguousarray(np.tile(base, (-(-a.ticks // len(base)), 1))[: a.ticks])
    K = len(X)
    if a.instructions:
        return instructions(a, X)
    with tempfile.TemporaryDirectory() as d:
        truth = cpp_queries(pathlib.Path(a.database), X, pathlib.Path(d), passes=a.repeats)
    cpp = truth["ns_per_query"]

    def best(fn):
        times = []
        for _ in range(a.repeats):
            ws = db.workspace()
            t0 = time.perf_counter()
            fn(ws)
            times.append(time.perf_counter() - t0)
        return 1e9 * min(times) / K

    batch = best(lambda ws: ws.query_batch(X))
    out = np.empty(db.nu)

    def loop_out(ws):
        q = ws.query
        for x in X:
            q(x, out)

    def loop_new(ws):
        q = ws.query
        for x in X:
            q(x)

    per_out = best(loop_out)
    per_new = best(loop_new)
    hits = (truth["status"] == 0).mean()
    print(f"database {a.database}: {db.controllers} controllers, {K} ticks, "
          f"{100 * hits:.2f} % from the database, "
          f"{truth['candidates_checked'].mean():.2f} candidates per tick")
    print(f"  C++ QueryWorkspace::query    {cpp:8.0f} ns/query  {1e3 / cpp:7.3f} M queries/s")
    for name, ns in (("Workspace.query_batch", batch), ("ws.query(x, out) loop", per_out),
                     ("ws.query(x) loop", per_new)):
        print(f"  {name:28s} {ns:8.0f} ns/query  {1e3 / ns:7.3f} M queries/s  "
              f"overhead {ns - cpp:+7.0f} ns")
    print(f"  batch throughput / per-call loop (out): {per_out / batch:.1f}x")
    return 0


PY_VARIANT = """
import sys, numpy as np, epc
db = epc.load(sys.argv[1])[0]
X = np.load(sys.argv[2]); ws = db.workspace(); out = np.empty(db.nu)
if sys.argv[3] == "batch":
    ws.query_batch(X)
elif sys.argv[3] == "out":
    for x in X: ws.query(x, out)
else:
    for x in X: ws.query(x)
"""


def collected(cmd):
    r = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"bench_python_query: {' '.join(cmd)}: exit {r.returncode}\n{r.stderr}")
    return int(re.search(r"Collected : (\d+)", r.stderr).group(1))


def instructions(a, X):
    k1, k2 = 2000, 12000
    if len(X) < k2:
        raise SystemExit("bench_python_query: --instructions needs --ticks >= 12000")
    counts = {}
    with tempfile.TemporaryDirectory() as d:
        for k in (k1, k2):
            raw = pathlib.Path(d) / f"p{k}.bin"
            X[:k].tofile(raw)
            counts[("C++", k)] = collected([a.truth, a.database, str(raw), str(raw) + ".out"])
            npy = pathlib.Path(d) / f"p{k}.npy"
            np.save(npy, X[:k])
            for v in ("batch", "out", "new"):
                counts[(v, k)] = collected([sys.executable, "-c", PY_VARIANT, a.database, str(npy), v])
    per = {v: (counts[(v, k2)] - counts[(v, k1)]) / (k2 - k1)
           for v in ("C++", "batch", "out", "new")}
    names = {"C++": "C++ QueryWorkspace::query", "batch": "Workspace.query_batch",
             "out": "ws.query(x, out) loop", "new": "ws.query(x) loop"}
    print(f"database {a.database}: instructions per query (callgrind, rows {k1}..{k2})")
    for v, n in per.items():
        extra = "" if v == "C++" else f"  overhead {n - per['C++']:+8.0f}"
        print(f"  {names[v]:28s} {n:9.0f}{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
