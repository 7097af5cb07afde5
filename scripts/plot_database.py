#!/usr/bin/env python3
"""Flies a reference log under a database and plots what it used.

    /usr/bin/python3 scripts/plot_database.py [--database out/default.h5]
        [--config datasets/configs/default.yaml]
        [--reference datasets/trajectories/synthetic_flight_100hz.csv] [--out out/database.png]

Loads the database (the main job, scripts/main_job.sh, writes out/default.h5), flies the CSV
reference through the config's plant under it (epc.simulate, as `epc simulate` flies) and
writes one PNG: the controller each block used at every tick (a solve or fallback marked), the
position against the reference, and the Markov transition matrix Phi of the first table, the
controllers ordered as the query's cold start tries them. Needs the epc Python module
(EPC_BUILD_PYTHON; PYTHONPATH=build/release/python) and matplotlib (Agg, no display).
"""
import argparse
import os
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--database", default=str(ROOT / "out" / "default.h5"))
    p.add_argument("--config", default=str(ROOT / "datasets" / "configs" / "default.yaml"))
    p.add_argument("--reference",
                   default=str(ROOT / "datasets" / "trajectories" / "synthetic_flight_100hz.csv"))
    p.add_argument("--out", default=str(ROOT / "out" / "database.png"))
    p.add_argument("--top", type=int, default=60,
                   help="most visited controllers shown in the transition matrix")
    a = p.parse_args(argv)
    try:
        import epc
    except ImportError as e:
        print(f"plot_database: the epc module is not importable ({e}); build with "
              "-DEPC_BUILD_PYTHON=ON and set PYTHONPATH=build/release/python", file=sys.stderr)
        return 2
    if not os.path.exists(a.database):
        print(f"plot_database: {a.database}: no such file (bash scripts/main_job.sh builds "
              "out/default.h5)", file=sys.stderr)
        return 2
    try:
        db = epc.load(a.database)[0]
        flight = epc.simulate(a.config, database=db, reference=a.reference)
    except epc.EpcError as e:
        print(f"plot_database: {e}", file=sys.stderr)
        return 2
    log = flight["log"]
    t = log["t"]

    fig = plt.figure(figsize=(13, 9))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1])
    ax = fig.add_subplot(grid[0, 0])
    ctl = log["controllers"]
    for b in range(ctl.shape[1]):
        ax.step(t, np.where(ctl[:, b] >= 0, ctl[:, b], np.nan), where="post", lw=0.9,
                label=f"block {b}")
    missed = log["status"] != int(epc.QueryStatus.DATABASE)
    if missed.any():
        ax.plot(t[missed], np.full(missed.sum(), -2), "rx", ms=4, label="solve / fallback")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("oriented controller")
    ax.set_title(f"controllers per tick: {100 * flight['coverage']:.2f} % from the database, "
                 f"{flight['mean_candidates']:.2f} candidates per hit")
    ax.legend(loc="upper right", fontsize=8)

    ax = fig.add_subplot(grid[1, 0])
    for i, name in enumerate("xyz"):
        line, = ax.plot(t, log["position"][:, i], lw=1.0, label=f"p_{name}")
        ax.plot(t, log["reference"][:, i], "--", lw=0.8, color=line.get_color())
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position [m] (dashed: reference)")
    ax.set_title(f"{os.path.basename(a.reference)}: tracking rms {flight['tracking_rms']:.3f} m")
    ax.legend(loc="upper right", fontsize=8)

    ax = fig.add_subplot(grid[:, 1])
    table = db.tables[0]
    order = np.asarray(table.cold_order)[: a.top]
    phi = table.transition_matrix()[np.ix_(order, order)].astype(float)
    rows = phi.sum(axis=1, keepdims=True)
    prob = np.divide(phi, rows, out=np.zeros_like(phi), where=rows > 0)
    im = ax.imshow(np.where(prob > 0, prob, np.nan), cmap="viridis", vmin=0, vmax=1,
                   interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, label="P(next | previous)")
    ax.set_xlabel("next controller (cold order rank)")
    ax.set_ylabel("previous controller (cold order rank)")
    ax.set_title(f"Markov transitions, table 0: {len(order)} of {table.oriented} controllers")
    fig.suptitle(f"{a.database}: database '{db.name}', {db.controllers} controllers")
    fig.tight_layout()
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f"plot_database: {a.out}: {len(t)} ticks, {flight['hits']} from the database, "
          f"{table.oriented} controllers in table 0")
    return 0


if __name__ == "__main__":
    sys.exit(main())
