#!/usr/bin/env python3
"""Figures and report.html for an `epc report` folder.

  report_html.py DIR

Reads DIR/report.json (schema/report_v1.md), the per-tick logs DIR/ticks/*.csv and the
artifact named in the JSON (h5py: visits and transition counts of the stored controllers),
draws the figures with matplotlib into DIR/fig_*.png and writes DIR/report.html, which
refers to them by relative name: the folder works offline as it is.
"""
import html
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

try:
    import h5py
except ImportError:  # the Phi figure needs it; everything else does not
    h5py = None


def load_ticks(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def save(fig, folder, name):
    fig.tight_layout()
    fig.savefig(os.path.join(folder, name), dpi=90)
    plt.close(fig)
    return name


def worst_trajectories(run, count=3):
    trajs = list(enumerate(run["trajectories"]))
    trajs.sort(key=lambda it: (it[1]["coverage"], it[0]))
    return trajs[:count]


def fig_controllers(folder, run, ticks):
    fig, axes = plt.subplots(len(ticks), 1, figsize=(9, 2.2 * len(ticks)), squeeze=False)
    for ax, (name, t) in zip(axes[:, 0], ticks):
        blocks = sorted(k for k in t if k.startswith("controller_"))
        for b in blocks:
            ax.step(t["t"], t[b], where="post", lw=0.8, label=b.replace("controller_", "block "))
        miss = t["status"] != 0
        ax.plot(t["t"][miss], np.full(miss.sum(), -1), "rx", ms=4, label="fallback")
        ax.set_ylabel("controller")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=7, loc="upper right", ncol=4)
    axes[-1, 0].set_xlabel("t [s]")
    return save(fig, folder, "fig_controllers.png")


def fig_latency(folder, ticks):
    fig, ax = plt.subplots(figsize=(9, 2.8))
    for name, t in ticks:
        ax.plot(t["t"], t["latency_us"], lw=0.6, label=name[:40])
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("query time [us]")
    ax.legend(fontsize=7)
    return save(fig, folder, "fig_latency.png")


def fig_tracking(folder, ticks):
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for name, t in ticks:
        for i, axis in enumerate("xyz"):
            axes[i].plot(t["t"], t["p" + axis] - t["r" + axis], lw=0.7, label=name[:40])
    for i, axis in enumerate("xyz"):
        axes[i].set_ylabel(f"e_{axis} [m]")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    return save(fig, folder, "fig_tracking.png")


def fig_constraints(folder, report, ticks):
    bounds = report.get("state_bounds", [])
    fig, ax = plt.subplots(figsize=(9, 3))
    names = ["px", "py", "pz", "vx", "vy", "vz"]
    for name, t in ticks:
        for b in bounds:
            col = names[b["state"]] if b["state"] < 6 else None
            if col:
                ax.plot(t["t"], t[col], lw=0.7, label=f"{col} {name[:30]}")
    for b in bounds:
        if b["state"] >= 6:  # the logs hold position and velocity only
            continue
        for v in (b["lower"], b["upper"]):
            if v is not None:
                ax.axhline(v, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("bounded state")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, ncol=2)
    else:  # e.g. the full-state model bounds only its attitude
        ax.text(0.5, 0.5, "no position or velocity bound", ha="center", va="center",
                transform=ax.transAxes)
    return save(fig, folder, "fig_constraints.png")


def fig_miss_map(folder, summary):
    mm = summary["miss_map"]
    ticks = np.array(mm["ticks"], dtype=float)
    misses = np.array(mm["misses"], dtype=float)
    rate = np.where(ticks > 0, misses / np.maximum(ticks, 1), np.nan)
    fig, ax = plt.subplots(figsize=(6, 4))
    im = ax.imshow(rate.T, origin="lower", aspect="auto", cmap="magma_r", vmin=0)
    se, ae = mm["speed_edges_m_s"], mm["acceleration_edges_m_s2"]
    ax.set_xticks(range(len(se)))
    ax.set_xticklabels([f">={v:g}" for v in se], fontsize=7)
    ax.set_yticks(range(len(ae)))
    ax.set_yticklabels([f">={v:g}" for v in ae], fontsize=7)
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("|a_ref| [m/s^2]")
    for i in range(ticks.shape[0]):
        for j in range(ticks.shape[1]):
            if ticks[i, j] > 0:
                ax.text(i, j, f"{int(misses[i, j])}/{int(ticks[i, j])}", ha="center",
                        va="center", fontsize=6, color="tab:blue")
    fig.colorbar(im, ax=ax, label="miss rate")
    ax.set_title("misses / ticks")
    return save(fig, folder, "fig_miss_map.png")


def fig_misses(folder, all_ticks):
    """Where the misses sit against the hits: position error, velocity against its bound and
    the reference acceleration against the input bound, over every tick of the subject."""
    if not all_ticks:
        return None
    cols = np.concatenate
    status = cols([t["status"] for t in all_ticks])
    miss = status != 0
    if not miss.any():
        return None
    err = cols([np.sqrt((t["px"] - t["rx"]) ** 2 + (t["py"] - t["ry"]) ** 2 +
                        (t["pz"] - t["rz"]) ** 2) for t in all_ticks])
    panels = [("|p - p_ref| [m]", err)]
    for key, label in (("velocity_ratio", "velocity / its bound"),
                       ("acceleration_ratio", "reference acceleration / input bound")):
        if all(key in t for t in all_ticks):
            v = cols([t[key] for t in all_ticks])
            if np.isfinite(v).any():
                panels.append((label, v))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 2.8), squeeze=False)
    for ax, (label, v) in zip(axes[0], panels):
        ok = np.isfinite(v)
        lo, hi = np.min(v[ok]), np.max(v[ok])
        bins = np.linspace(lo, hi if hi > lo else lo + 1, 30)
        ax.hist(v[ok & ~miss], bins=bins, density=True, alpha=0.5, label="hits")
        ax.hist(v[ok & miss], bins=bins, density=True, alpha=0.6, label="misses")
        ax.set_xlabel(label, fontsize=8)
        ax.set_yticks([])
    axes[0, 0].legend(fontsize=7)
    return save(fig, folder, "fig_misses.png")


def misses_section(report, run):
    """HTML for the miss explanations of the subject (schema/report_v1.md, `misses`)."""
    m = run.get("misses")
    e = html.escape
    if m is None:
        return []
    out = ["<h2>Misses explained</h2>"]
    if m["ticks"] == 0:
        return out + ["<p>Every tick was answered from the database.</p>"]
    out.append(
        f"<p>{m['ticks']} ticks were not answered from the database ({m['fallback']} fallback, "
        f"{m['last_resort']} last resort, {m['rejected_input']} rejected). For each block that "
        "missed, the stored controller of its table that comes closest to applying at the "
        "tick's parameters is found (smallest worst violation of its KKT conditions), and its "
        "failed rows are listed: <i>primal</i>, its plan would break the row (the row should be "
        "active); <i>dual</i>, the row is active with a negative multiplier (it should be "
        "released).</p>")
    out.append("<table><tr><th>block</th><th>table</th><th>misses</th></tr>")
    for b in m["by_block"]:
        out.append(f"<tr><td>{b['block']}</td><td>{b['table']}</td><td>{b['misses']}</td></tr>")
    out.append("</table>")
    out.append("<h3>Failed rows of the nearest controllers</h3><table><tr><th>row kind</th>"
               "<th>condition</th><th>largest failure (block misses)</th>"
               "<th>among the failures</th><th>largest amount</th></tr>")
    for k in m["by_row_kind"][:12]:
        out.append(f"<tr><td>{e(k['kind'])}</td><td>{k['condition']}</td><td>{k['primary']}</td>"
                   f"<td>{k['block_misses']}</td><td>{fmt(k['max_amount'])}</td></tr>")
    out.append("</table>")
    out.append("<h3>At misses and at hits</h3><table><tr><th></th><th>misses: median / p90 / "
               "max</th><th>hits: median / p90 / max</th></tr>")
    names = [("position_error_m", "|p - p_ref| [m]"),
             ("velocity_ratio", "velocity / its bound" +
              ("" if m["velocity_bounded"] else " (no velocity bound)")),
             ("reference_acceleration_m_s2", "|a_ref| [m/s^2]"),
             ("acceleration_ratio", "reference acceleration / input bound")]

    def q(d):
        return " / ".join(fmt(d[k]) for k in ("median", "p90", "max"))

    for key, label in names:
        out.append(f"<tr><td>{e(label)}</td><td>{q(m['at_misses'][key])}</td>"
                   f"<td>{q(m['at_hits'][key])}</td></tr>")
    out.append(f"<tr><td>nearest controller's worst violation</td>"
               f"<td>{q(m['at_misses']['nearest_worst_violation'])}</td><td>-</td></tr>")
    out.append("</table>")
    records = m["records"]
    if records:
        trajs = run["trajectories"]
        worst = sorted(records, key=lambda r: -max([b["worst_violation"] or 0
                                                    for b in r["blocks"]] or [0]))[:15]
        out.append("<h3>The misses farthest from a stored controller</h3><table><tr>"
                   "<th>trajectory</th><th>t [s]</th><th>|p - p_ref| [m]</th><th>v / bound</th>"
                   "<th>|a_ref| [m/s^2]</th><th>block</th><th>nearest</th>"
                   "<th>failed rows (amount)</th></tr>")
        for r in worst:
            v = r["velocity"]["ratio"] if r["velocity"] else None
            for b in r["blocks"] or [None]:
                rows = ", ".join(f"{x['name']} ({x['condition']} {fmt(x['amount'])})"
                                 for x in (b["violated_rows"][:3] if b else []))
                out.append(
                    f"<tr><td>{e(trajs[r['trajectory']]['name'][:50])}</td><td>{fmt(r['t'])}</td>"
                    f"<td>{fmt(r['position_error_m'])}</td><td>{fmt(v)}</td>"
                    f"<td>{fmt(r['reference_acceleration_m_s2'])}</td>"
                    f"<td>{b['block'] if b else '-'}</td>"
                    f"<td>{b['nearest_controller'] if b else '-'}</td><td>{e(rows)}</td></tr>")
        out.append("</table>")
    return out


def fig_candidates(folder, runs):
    fig, ax = plt.subplots(figsize=(6, 3))
    for run in runs:
        h = np.array(run["summary"]["candidates_histogram"], dtype=float)
        ax.bar(np.arange(len(h)) + (0.4 if run is not runs[0] else 0.0), h, width=0.4,
               label=run["label"])
    ax.set_yscale("log")
    ax.set_xlabel("candidates checked per query (last bin: or more)")
    ax.set_ylabel("queries")
    ax.legend(fontsize=7)
    return save(fig, folder, "fig_candidates.png")


def fig_phi(folder, run):
    if h5py is None or not os.path.exists(run["artifact"]):
        return None
    with h5py.File(run["artifact"], "r") as f:
        t = f[f"databases/{run['database']}/tables/0"]
        visits = t["visits"][()]
        frm, to, cnt = t["phi_from"][()], t["phi_to"][()], t["phi_count"][()]
    top = np.argsort(-visits, kind="stable")[:40]
    pos = {int(o): i for i, o in enumerate(top)}
    m = np.zeros((len(top), len(top)))
    for a, b, c in zip(frm, to, cnt):
        if int(a) in pos and int(b) in pos:
            m[pos[int(a)], pos[int(b)]] = c
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    im = ax.imshow(np.log10(m + 1), cmap="viridis")
    ax.set_xlabel("to (40 most visited, by visits)")
    ax.set_ylabel("from")
    fig.colorbar(im, ax=ax, label="log10(1 + transitions)")
    ax.set_title("Phi of table 0")
    return save(fig, folder, "fig_phi.png")


def size_section(run):
    """The build's coverage against size (the artifact's budget.* and size_curve.*)."""
    size = run.get("build_size")
    if not size or not size.get("curve"):
        return []
    b = size.get("budget", {})
    budget = (f"{b['max_bytes'] / 1024:.0f} KiB" if b.get("max_bytes") else "none")
    out = ["<h2>Coverage against size (measured by the build)</h2>",
           f"<p>This database: {b.get('bytes', 0) / 1024:.1f} KiB as an artifact, byte budget "
           f"{html.escape(budget)}. Below: the database pruned to smaller bounds per table (least "
           "visited controllers removed), each flown again over the build's evaluation set; "
           "choose <code>max_bytes</code> from it.</p>",
           "<table><tr><th>bound per table</th><th>controllers</th><th>size [KiB]</th>"
           "<th>coverage</th></tr>"]
    for p in size["curve"]:
        out.append(f"<tr><td>{p.get('per_table', 0):.0f}</td><td>{p.get('controllers', 0):.0f}"
                   f"</td><td>{p.get('bytes', 0) / 1024:.1f}</td>"
                   f"<td>{100 * p.get('coverage', 0):.3f} %</td></tr>")
    out.append("</table>")
    return out


def fmt(v, digits=3):
    if v is None:
        return "-"
    if isinstance(v, int) or (isinstance(v, float) and v.is_integer() and abs(v) < 1e12):
        return str(int(v))
    return f"{v:.{digits}g}"


def summary_rows(run):
    s = run["summary"]
    return [
        ("controllers", fmt(s["controllers"])),
        ("queries", fmt(s["queries"])),
        ("fallback calls", fmt(s["fallback_calls"])),
        ("coverage", f"{100 * s['coverage']:.3f} %"),
        ("candidates per query (mean / p99 / max)",
         f"{s['candidates_checked']['mean']:.2f} / {fmt(s['candidates_checked']['p99'])} / "
         f"{fmt(s['candidates_checked']['max'])}"),
        ("predicted candidates per hit (Markov / scan)",
         f"{run['markov']['predicted_candidates_per_hit_markov']:.2f} / "
         f"{run['markov']['predicted_candidates_per_hit_scan']:.2f} "
         f"(measured {run['markov']['measured_candidates_per_hit']:.2f})"),
        ("query latency [us] (median / p99 / max)",
         f"{s['query_latency_us']['median']:.2f} / {s['query_latency_us']['p99']:.2f} / "
         f"{s['query_latency_us']['max']:.2f}"),
        ("tracking MAE [m] (x / y / z)",
         " / ".join(f"{s['tracking_mae_m'][a]:.4f}" for a in "xyz")),
        ("constraint violations (worst excess)",
         f"{s['constraint_violations']} ({s['worst_violation']:.3g})"),
        ("controller switches", fmt(s["controller_switches"])),
        ("misses per block", ", ".join(f"{b['block']}: {b['misses']}"
                                       for b in run["misses"]["by_block"])
         if run.get("misses") else "-"),
        ("inner-loop coverage (fallback calls)",
         f"{100 * run['inner_loop']['coverage']:.3f} % ({run['inner_loop']['fallback_calls']})"
         if run.get("inner_loop") else "-"),
    ]


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folder = sys.argv[1]
    with open(os.path.join(folder, "report.json")) as f:
        report = json.load(f)
    runs = report["runs"]
    main_run = runs[0]
    worst = worst_trajectories(main_run)
    ticks = [(t["name"], load_ticks(os.path.join(folder, t["ticks_file"]))) for _, t in worst]
    all_ticks = [load_ticks(os.path.join(folder, t["ticks_file"]))
                 for t in main_run["trajectories"]]
    figures = [
        ("Controller used over time (the least covered trajectories)",
         fig_controllers(folder, main_run, ticks)),
        ("Query time over time", fig_latency(folder, ticks)),
        ("Tracking error", fig_tracking(folder, ticks)),
        ("Constraint satisfaction: bounded states against their bounds",
         fig_constraints(folder, report, ticks)),
        ("Where the misses happen", fig_miss_map(folder, main_run["summary"])),
        ("Misses against hits", fig_misses(folder, all_ticks)),
        ("Candidates checked per query", fig_candidates(folder, runs)),
        ("Transitions between the most visited controllers", fig_phi(folder, main_run)),
    ]
    e = html.escape
    out = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>epc report</title>",
           "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
           "padding:3px 8px;font-size:13px}th{background:#eee}img{max-width:100%}"
           ".bad{color:#b00}</style></head><body>",
           "<h1>Database coverage report</h1>",
           f"<p>Artifact <code>{e(main_run['artifact'])}</code>, evaluation set "
           f"<code>{e(report['evaluation'])}</code>, plant: {e(report['plant'])}.</p>",
           "<h2>Summary</h2><table><tr><th></th>"]
    out += [f"<th>{e(r['label'])}</th>" for r in runs]
    out.append("</tr>")
    rows = [summary_rows(r) for r in runs]
    for i, (label, _) in enumerate(rows[0]):
        out.append(f"<tr><td>{e(label)}</td>" +
                   "".join(f"<td>{e(r[i][1])}</td>" for r in rows) + "</tr>")
    out.append("</table>")
    out.append("<h2>Per trajectory</h2><table><tr><th>trajectory</th><th>queries</th>"
               "<th>coverage</th><th>fallback</th><th>candidates mean</th>"
               "<th>latency p99 [us]</th><th>MAE x / y / z [m]</th><th>violations</th></tr>")
    for t in main_run["trajectories"]:
        cls = " class='bad'" if t["coverage"] < 0.99 else ""
        out.append(
            f"<tr><td>{e(t['name'])}</td><td>{t['queries']}</td>"
            f"<td{cls}>{100 * t['coverage']:.2f} %</td><td>{t['fallback_calls']}</td>"
            f"<td>{t['candidates_checked']['mean']:.2f}</td>"
            f"<td>{t['query_latency_us']['p99']:.2f}</td><td>"
            + " / ".join(f"{t['tracking_mae_m'][a]:.3f}" for a in "xyz")
            + f"</td><td>{t['constraint_violations']}</td></tr>")
    out.append("</table>")
    out += misses_section(report, main_run)
    out += size_section(main_run)
    out.append("<h2>Figures</h2>")
    for title, name in figures:
        if name:
            out.append(f"<h3>{e(title)}</h3><img src='{e(name)}' alt='{e(title)}'>")
    mk = main_run["markov"]
    out.append("<h2>Markov chain of the stored controllers</h2><table><tr><th>table</th>"
               "<th>controllers</th><th>expected candidates (Markov / scan)</th>"
               "<th>recurrent classes (largest)</th><th>transient</th>"
               "<th>never entered</th></tr>")
    for t in mk["tables"]:
        out.append(f"<tr><td>{t['table']}</td><td>{t['controllers']}</td>"
                   f"<td>{t['expected_candidates_markov']:.2f} / "
                   f"{t['expected_candidates_scan']:.2f}</td><td>{t['recurrent_classes']} "
                   f"({t['largest_recurrent_class']})</td><td>{t['transient']}</td>"
                   f"<td>{len(t['never_entered'])}</td></tr>")
    out.append("</table></body></html>")
    with open(os.path.join(folder, "report.html.tmp"), "w") as f:
        f.write("\n".join(out))
    os.replace(os.path.join(folder, "report.html.tmp"), os.path.join(folder, "report.html"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
