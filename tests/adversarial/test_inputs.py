"""Hostile values in configs, reference CSVs and command-line options.

Every case runs epc on one hostile input and asserts the exit code, that stderr names the
file (and the key or line), shows no raw exception text or 300-digit number, and that no
output is left behind. The numeric leaves of the committed vehicle, problem, exploration and
evaluation configs are found programmatically and a deterministic subset of them is set to
NaN, infinity and 1e308 (the configs are small, so a few per file cover every field class).
"""
import math
import os
import random
import shutil
import signal
import subprocess
import time

import yaml

from adversary import Suite

s = Suite()
# Everything runs in the work folder with short relative paths: messages stay readable and
# the harness's check for runaway numbers (no token of more than 40 characters with a
# digit) does not trip over a long folder name.
W = s.work
shutil.copytree(s.path("datasets"), os.path.join(W, "d"))
CONFIG = "d/c.yaml"
FILES = {
    "vehicle": "d/vehicles/hexarotor.yaml",
    "problem": "d/problems/outer_loop.yaml",
    "exploration": "d/explorations/ci_small.yaml",
    "evaluation": "d/evaluation/ci_small.yaml",
}


def at(path):
    return os.path.join(W, path)


with open(at(CONFIG), "w", encoding="utf-8") as f:
    f.write("vehicle: vehicles/hexarotor.yaml\nproblem: problems/outer_loop.yaml\n"
            "exploration: explorations/ci_small.yaml\nevaluation: evaluation/ci_small.yaml\n")
ORIGINAL = {k: open(at(p), encoding="utf-8").read() for k, p in FILES.items()}


def restore():
    for k, p in FILES.items():
        with open(at(p), "w", encoding="utf-8") as f:
            f.write(ORIGINAL[k])


def write(path, text, mode="w"):
    """Writes `path` (relative to the work folder); returns it."""
    with open(at(path), mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
        f.write(text)
    return path


def build(name, config=CONFIG, extra=()):
    """epc build CONFIG into an empty folder; returns (result, folder)."""
    out = s.scratch(name)
    return s.run(["build", config, "-o", os.path.join(out, "db.h5"), "--no-evaluation", "-q"]
                 + list(extra), timeout=60, cwd=W), out


def refused(name, names, config=CONFIG, extra=(), rc=2):
    result, out = build(name, config, extra)
    s.expect(name, result, rc, names=names, leftovers_in=out)
    restore()


def edit(which, old, new):
    text = ORIGINAL[which]
    assert old in text, (which, old)
    write(FILES[which], text.replace(old, new, 1))


def family_config(name, families, simulator="{plant: rigid_body}"):
    """A build config of the committed vehicle and problem with these families."""
    d = "f_" + name
    s.scratch(d)
    write(os.path.join(d, "exploration.yaml"),
          f"simulator: {simulator}\ncheckpoint_interval: 30\ntrajectories:\n{families}")
    return write(os.path.join(d, "build.yaml"),
                 f"vehicle: ../{FILES['vehicle']}\nproblem: ../{FILES['problem']}\n"
                 "exploration: exploration.yaml\n")


def csv_config(name, text, limits="", mode="w"):
    cfg = family_config(name, f"  - family: csv\n    files: [ref.csv]\n{limits}")
    path = write(os.path.join(os.path.dirname(cfg), "ref.csv"), text, mode)
    return cfg, path


def rows(n, step, cell=None):
    """t,px,py,pz rows; `cell` = (row, text) replaces px of that row."""
    lines = ["t,px,py,pz"]
    for k in range(n):
        px = cell[1] if cell and cell[0] == k else "0"
        lines.append(f"{k * step:.6f},{px},0,1")
    return "\n".join(lines) + "\n"


# ---- 6: the prediction step -----------------------------------------------------------
for dt in ("1e20", "1e10", "1e-300", "20", "0.00001"):
    edit("problem", "dt: 0.1 ", f"dt: {dt} ")
    refused(f"dt {dt}", ["outer_loop.yaml:6:", "key 'dt'", "0.0001..10 s" if float(dt) <= 1e9
                         else "at most 1e+09"])

# ---- 10: gravity is reported at its own line ------------------------------------------
edit("vehicle", "gravity: 9.81", "gravity: 0")
refused("gravity 0 at line 10", ["hexarotor.yaml:10:", "key 'gravity'"])

# ---- 11: duplicate keys and a second document ------------------------------------------
edit("problem", "horizon: 10 ", "horizon: 10\nhorizon: 30 ")
refused("duplicate key names both lines",
        ["outer_loop.yaml:8:", "duplicate key 'horizon'", "first given at line 7"])
write(FILES["vehicle"], ORIGINAL["vehicle"] + "---\nmass: 1\n")
refused("second YAML document", ["hexarotor.yaml:", "second YAML document"])

# ---- 19: byte order marks --------------------------------------------------------------
# A BOM is skipped: the error is the real one further down (gravity), not the first key.
write(FILES["vehicle"], b"\xef\xbb\xbf" + ORIGINAL["vehicle"].replace(
    "gravity: 9.81", "gravity: -1").encode(), "wb")
refused("BOM in YAML is skipped", ["hexarotor.yaml:10:", "key 'gravity'"])
cfg, csv = csv_config("bom", b"\xef\xbb\xbf" + rows(10, 0.05, (3, "nan")).encode(), mode="wb")
refused("BOM in CSV is skipped", [csv + ":5:", "column 'px'", "finite"], config=cfg)

# ---- 7: durations and the interrupt ----------------------------------------------------
edit("exploration", "duration: 6\n", "duration: 1e9\n")
refused("family duration 1e9", ["ci_small.yaml:", "'trajectories[0].duration'", "3600 s"])
edit("exploration", "duration: 6\n", "duration: 3601\n")
refused("family duration just over the limit", ["'trajectories[0].duration'", "3600 s"])
edit("exploration", "hold: [1.0, 2.0]", "hold: 2000")
refused("step plan longer than the limit", ["ci_small.yaml:", "'trajectories[2]'", "max_duration"])
edit("exploration", "settle_time: 0.5", "settle_time: 1e8")
refused("settle time 1e8", ["ci_small.yaml:", "'flight.settle_time'", "3600 s"])
cfg, csv = csv_config("sparse", "t,px,py,pz\n0,0,0,1\n1e7,0,0,1\n2e7,0,0,1\n3e7,0,0,1\n")
refused("CSV samples 1e7 s apart", [csv + ":3:", "column 't'", "time step"], config=cfg)

# SIGTERM 1.5 s into a long (allowed) flight: the build stops within a second or so with
# the interrupt status and its checkpoint, and writes no artifact.
cfg = family_config("long", "  - family: circle\n    count: 2\n    duration: 3000\n")
out = s.scratch("interrupt")
art = os.path.join(out, "db.h5")
p = subprocess.Popen([s.epc, "build", cfg, "-o", art, "--threads", "1", "--no-evaluation"],
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                     stdin=subprocess.DEVNULL, cwd=W)
time.sleep(1.5)
t0 = time.monotonic()
p.send_signal(signal.SIGTERM)
try:
    _, err = p.communicate(timeout=20)
except subprocess.TimeoutExpired:
    p.kill()
    _, err = p.communicate()
stop_s = time.monotonic() - t0
s.check("SIGTERM stops a long flight between ticks",
        p.returncode == 128 + signal.SIGTERM and stop_s < 3.0 and "interrupted" in err
        and os.path.exists(art + ".checkpoint") and not os.path.exists(art),
        f"rc {p.returncode}, {stop_s:.2f} s after the signal, stderr: {err[-400:]}")

# SIGTERM during the evaluation after the artifact is written: the build ends at once with
# the interrupt status, and the artifact it wrote is complete.
cfg = family_config("evalsig", "  - family: circle\n    duration: 0.5\n")
write(os.path.join(os.path.dirname(cfg), "evaluation.yaml"),
      "trajectories:\n  - family: circle\n    count: 2\n    duration: 3000\n")
with open(at(cfg), "a", encoding="utf-8") as f:
    f.write("evaluation: evaluation.yaml\n")
out = s.scratch("interrupt_evaluation")
art = os.path.join(out, "db.h5")
p = subprocess.Popen([s.epc, "build", cfg, "-o", art, "--threads", "1"],
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                     stdin=subprocess.DEVNULL, cwd=W)
deadline = time.monotonic() + 60
while not os.path.exists(art) and time.monotonic() < deadline and p.poll() is None:
    time.sleep(0.05)
time.sleep(0.5)
t0 = time.monotonic()
p.send_signal(signal.SIGTERM)
try:
    p.communicate(timeout=20)
except subprocess.TimeoutExpired:
    p.kill()
    p.communicate()
stop_s = time.monotonic() - t0
inspected = s.run(["inspect", art]) if os.path.exists(art) else (-1, "", "no artifact")
s.check("SIGTERM during the evaluation ends the build at once, the artifact complete",
        p.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM) and stop_s < 3.0
        and inspected[0] == 0 and sorted(os.listdir(out)) == ["db.h5"],
        f"rc {p.returncode}, {stop_s:.2f} s after the signal, inspect rc {inspected[0]}, "
        f"folder {sorted(os.listdir(out))}")

# ---- 8: huge finite CSV values and tiny steps ------------------------------------------
cfg, csv = csv_config("huge", rows(10, 0.05, (4, "1e300")))
refused("CSV px = 1e300", [csv + ":6:", "column 'px'", "got '1e300'"], config=cfg)
cfg, csv = csv_config("tiny", "t,px,py,pz\n0,0,0,1\n1e-300,0,0,1\n1,0,0,1\n2,0,0,1\n")
refused("CSV step of 1e-300 s", [csv + ":3:", "column 't'", "1e-300"], config=cfg)
jump = "t,px,py,pz\n" + "".join(f"{k * 0.001:.3f},{0 if k < 100 else 9000},0,1\n"
                                for k in range(200))
cfg, csv = csv_config("jump", jump)
refused("CSV position jump: derived speed", [csv + ":", "max_speed"], config=cfg)
# The same 1e300 cell in a report's CSV (a tiny artifact built once).
tiny = family_config("tiny", "  - family: circle\n    duration: 0.5\n")
art_dir = s.scratch("artifact")
artifact = os.path.join(art_dir, "tiny.h5")
rc, _, err = s.run(["build", tiny, "-o", artifact, "--no-evaluation", "-q"], cwd=W)
if s.check("tiny artifact builds", rc == 0, err[-400:]):
    s.scratch("r_csv")
    report_csv = write("r_csv/ref.csv", rows(10, 0.05, (4, "1e300")))
    out = s.scratch("report_out")
    s.expect("report CSV px = 1e300",
             s.run(["report", artifact, "--eval", report_csv, "-o", os.path.join(out, "r")],
                   cwd=W),
             2, names=[report_csv + ":6:", "column 'px'"], leftovers_in=out)
    # A folder of logs in which one *.csv is a FIFO: refused by name, not skipped or opened.
    logs = s.scratch("r_folder")
    write("r_folder/a.csv", rows(10, 0.05))
    os.mkfifo(os.path.join(logs, "b.csv"))
    s.expect("report --eval a folder holding a FIFO named .csv",
             s.run(["report", artifact, "--eval", logs, "-o", os.path.join(out, "r")], cwd=W,
                   timeout=30),
             2, names=[os.path.join(logs, "b.csv"), "FIFO"], leftovers_in=out)
    empty = s.scratch("r_empty")
    s.expect("report --eval a folder without .csv",
             s.run(["report", artifact, "--eval", empty, "-o", os.path.join(out, "r")], cwd=W),
             2, names=[empty, "no .csv file"], leftovers_in=out)

# ---- 18: rows past the sample limit (a family's limit lowered so the case is fast) -----
cfg, csv = csv_config("rows", rows(1001, 0.01), "    limits: {max_samples: 1000}\n")
refused("CSV past its row limit", [csv + ":1002:", "more than 1000 rows"], config=cfg)

# ---- CSV structure -----------------------------------------------------------------------
for name, text, names in [
    ("NaN cell", rows(10, 0.05, (2, "NaN")), [":4:", "column 'px'"]),
    ("duplicate column", "t,px,py,pz,px\n0,0,0,1,0\n", [":1:", "duplicate column"]),
    ("missing column", "t,px,py\n0,0,0\n", [":1:", "column 'pz'"]),
    ("time going back", "t,px,py,pz\n0,0,0,1\n0.2,0,0,1\n0.1,0,0,1\n0.3,0,0,1\n",
     [":4:", "increase strictly"]),
]:
    cfg, csv = csv_config(name.replace(" ", "_"), text)
    refused("CSV " + name, [csv] + names, config=cfg)

# ---- 12: command-line options ------------------------------------------------------------
for opt, value in [("--seed", "-1"), ("--seed", "18446744073709551616"), ("--seed", "1e23"),
                   ("--seed", "0x10"), ("--checkpoint-interval", "nan"),
                   ("--checkpoint-interval", "inf"), ("--checkpoint-interval", "-1"),
                   ("--threads", "1e300"), ("--threads", "0")]:
    refused(f"build {opt} {value}", [opt], extra=[opt, value])
out = s.scratch("cli")
for args, opt in [(["simulate", CONFIG, "--radius", "nan"], "--radius"),
                  (["simulate", CONFIG, "--duration", "1e308"], "--duration"),
                  (["simulate", CONFIG, "--seed", "-1"], "--seed"),
                  (["validate", CONFIG, "--seed", "1e23"], "--seed"),
                  (["validate", CONFIG, "--samples", "-5"], "--samples"),
                  (["tune", CONFIG, "--kp", "1", "--kd", "1", "--eps", "nan"], "--eps"),
                  (["wind-field", "--config", CONFIG, "--step", "inf"], "--step"),
                  (["merge", CONFIG, CONFIG, "-o", os.path.join(out, "m.h5"), "--max-per-table", "-1"],
                   "--max-per-table")]:
    s.expect(" ".join(args[:1] + args[-2:]), s.run(args, cwd=W), 2, names=[opt],
             leftovers_in=out)

# ---- hostile numbers in every field class of the four committed configs ----------------


def leaves(node, path=""):
    """(key path as epc names it, setter) of every numeric leaf."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, f"{path}[{i}]")
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


def set_leaf(doc, path, value):
    parts = []
    for piece in path.replace("[", ".[").split("."):
        parts.append(int(piece[1:-1]) if piece.startswith("[") else piece)
    node = doc
    for p in parts[:-1]:
        node = node[p]
    node[parts[-1]] = value


rng = random.Random(20261222)
hostile = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308]
for which, path in FILES.items():
    doc = yaml.safe_load(ORIGINAL[which])
    all_leaves = list(leaves(doc))
    for k, leaf in enumerate(sorted(rng.sample(all_leaves, min(5, len(all_leaves))))):
        value = hostile[k % len(hostile)]
        changed = yaml.safe_load(ORIGINAL[which])
        set_leaf(changed, leaf, value)
        write(path, yaml.safe_dump(changed, sort_keys=False))
        refused(f"{which} {leaf} = {value}", [os.path.basename(path) + ":", f"'{leaf}'"])

# ---- counts, matrices, nesting, aliases --------------------------------------------------
edit("problem", "horizon: 10 ", "horizon: 1000000000 ")
refused("horizon 1e9", ["outer_loop.yaml:7:", "'horizon'"])
edit("problem", "horizon: 10 ", "horizon: -1 ")
refused("horizon -1", ["outer_loop.yaml:7:", "'horizon'"])
edit("exploration", "count: 40", "count: 2000000000")
refused("family count 2e9", ["ci_small.yaml:", "'trajectories[0].count'"])
edit("exploration", "count: 40", "count: -5")
refused("family count -5", ["ci_small.yaml:", "'trajectories[0].count'"])
edit("exploration", "max_controllers_per_table: 60", "max_controllers_per_table: -1")
refused("max controllers -1", ["ci_small.yaml:", "'max_controllers_per_table'"])
big = "[" + ", ".join("[" + ", ".join(["0.1"] * 400) + "]" for _ in range(400)) + "]"
edit("vehicle", "inertia:", f"inertia: {big}\nxinertia:")
refused("400 x 400 inertia (160000 nodes)", ["hexarotor.yaml:", "YAML nodes"])
write(FILES["vehicle"], "mass: " + "[" * 50000 + "]" * 50000 + "\n")
refused("nesting 50000 deep", ["hexarotor.yaml:"])
bomb = "a0: &a0 [" + ", ".join(["lol"] * 10) + "]\n" + "".join(
    f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n" for i in range(1, 10))
write(FILES["problem"], ORIGINAL["problem"] + bomb)
t0 = time.monotonic()
result, out = build("billion laughs")
s.expect("billion laughs", result, 2, names=["outer_loop.yaml:", "YAML nodes"], leftovers_in=out)
s.check("billion laughs is refused at once", time.monotonic() - t0 < 20,
        f"{time.monotonic() - t0:.1f} s")
restore()

s.finish()
