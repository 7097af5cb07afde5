#!/usr/bin/env python3
"""Figures of an `epc mission` folder (docs/mission.md).

  mission_figures.py DIR

Reads DIR/mission.json and DIR/mission_ticks.csv and draws, with matplotlib:
  DIR/fig_mission_path.png      the true 3-D path coloured by the manager's mode, the
                                reference dashed, the touchdowns and their landing points;
  DIR/fig_mission_tracking.png  the distance between the true position and the reference over
                                time, the mode segments as bands, the events' answers marked.
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MODES = ["idle", "takeoff", "hover", "trajectory", "step", "land", "emergency"]
COLOURS = dict(zip(MODES, ["#888888", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
                           "#d62728"]))


def load(folder):
    with open(os.path.join(folder, "mission.json")) as f:
        mission = json.load(f)
    with open(os.path.join(folder, "mission_ticks.csv")) as f:
        header = f.readline().strip().split(",")
        rows = [line.strip().split(",") for line in f if line.strip()]
    cols = {h: i for i, h in enumerate(header)}
    num = lambda name: np.array([float(r[cols[name]]) for r in rows])
    ticks = {h: num(h) for h in header if h != "mode"}
    ticks["mode"] = [r[cols["mode"]] for r in rows]
    return mission, ticks


def path_figure(mission, ticks, out):
    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(ticks["x_ref"], ticks["y_ref"], ticks["z_ref"], "k--", lw=0.7, label="reference")
    modes = ticks["mode"]
    start = 0
    seen = set()
    for k in range(1, len(modes) + 1):
        if k == len(modes) or modes[k] != modes[start]:
            m = modes[start]
            sl = slice(start, min(k + 1, len(modes)))
            ax.plot(ticks["x"][sl], ticks["y"][sl], ticks["z"][sl], color=COLOURS[m], lw=1.8,
                    label=m if m not in seen else None)
            seen.add(m)
            start = k
    for td in mission["touchdowns"]:
        p, t = td["point"], td["target"]
        ax.scatter([t[0]], [t[1]], [t[2]], marker="x", color="k", s=40)
        ax.scatter([p[0]], [p[1]], [p[2]], marker="o", color=COLOURS[td["mode"]], s=20)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("%s: modes over the path" % (mission["title"] or mission["mission"]))
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110, metadata={"Software": None})
    plt.close(fig)


def tracking_figure(mission, ticks, out):
    fig, ax = plt.subplots(figsize=(10, 4))
    seen = set()
    for s in mission["modes"]:
        m = s["mode"]
        ax.axvspan(s["entered_at"], s["left_at"], color=COLOURS[m], alpha=0.15,
                   label=m if m not in seen else None)
        seen.add(m)
    err = np.where(np.array([m for m in ticks["mode"]]) == "idle", np.nan, ticks["error"])
    ax.semilogy(ticks["t"], np.maximum(err, 1e-5), "k", lw=0.8, label="|p - p_ref|")
    for e in mission["events"]:
        if e["accepted"] is None:
            ax.axvline(e["at"], color="#d62728", ls=":", lw=1)
            continue
        ax.axvline(e["at"], color="#2ca02c" if e["accepted"] else "#d62728", lw=0.8,
                   ls="-" if e["accepted"] else "--")
    ax.set_xlabel("t [s]  (events: accepted solid, refused dashed, faults dotted)")
    ax.set_ylabel("tracking error [m]")
    ax.set_xlim(0, mission["duration"])
    ax.legend(loc="upper right", fontsize=8, ncol=4)
    fig.tight_layout()
    fig.savefig(out, dpi=110, metadata={"Software": None})
    plt.close(fig)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    folder = sys.argv[1]
    mission, ticks = load(folder)
    path_figure(mission, ticks, os.path.join(folder, "fig_mission_path.png"))
    tracking_figure(mission, ticks, os.path.join(folder, "fig_mission_tracking.png"))


if __name__ == "__main__":
    main()
