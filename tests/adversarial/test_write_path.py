"""The write path and the file handling of the CLI: outputs that are special files, inputs,
symlinks or in missing folders; write errors (EFBIG through RLIMIT_FSIZE); planted files at
temporary names; temporaries of killed runs; inputs that are folders, FIFOs or sockets; and
merges whose visit counts do not fit 64 bits.

Every case asserts the exit code, that stderr names the file, and that nothing is left
behind in the case's folder. One tiny artifact is built once and reused.
"""
import os
import resource
import signal
import socket
import stat
import subprocess
import time

import numpy as np

import adversary
from adversary import Suite, first_database, forge, replace

# Fixed timestamps: a build's bytes depend on its inputs only, so outputs can be compared.
os.environ["SOURCE_DATE_EPOCH"] = "1700000000"
s = Suite()
base_dir = s.scratch("base")
INT64_MAX = np.iinfo(np.int64).max


def write(path, text):
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def read(path):
    with open(path, "rb") as f:
        return f.read()


def tiny_config(folder, count=2, name="tiny"):
    """A build config of `count` short flights per family (absolute paths inside)."""
    exploration = write(os.path.join(folder, name + "_exploration.yaml"), f"""\
simulator: {{plant: double_integrator, outer_rate: 100}}
flight: {{settle_time: 0.2}}
max_controllers_per_table: 12
trajectories:
  - {{family: circle, count: {count}, seed: 1, radius: [0.5, 3.0], speed: [1.0, 3.0],
     height: [0.5, 2.0], duration: 3}}
  - {{family: step, count: {count}, seed: 3, steps: [2, 3],
     box: {{x: [-3, 3], y: [-3, 3], z: [0.5, 2]}}, hold: [0.5, 1.0], duration: 3}}
""")
    return write(os.path.join(folder, name + ".yaml"), f"""\
vehicle: {s.path('datasets', 'vehicles', 'hexarotor.yaml')}
problem: {s.path('datasets', 'problems', 'outer_loop.yaml')}
exploration: {exploration}
""")


config = tiny_config(base_dir)
# Long enough (several times the start-up) to write several checkpoints 0.05 s apart.
long_config = tiny_config(base_dir, count=60, name="long")
base = os.path.join(base_dir, "base.hdf")
t0 = time.monotonic()
built = s.run(["build", long_config, "-o", base, "--no-evaluation", "-q", "--threads", "1",
               "--name", "db"], timeout=300)
long_seconds = time.monotonic() - t0
if not s.expect("the base artifact builds", built, 0):
    s.finish()
csv_file = s.path("datasets", "trajectories", "synthetic_flight_20hz.csv")


def build(out, cfg=config, extra=(), **kw):
    return s.run(["build", cfg, "-o", out, "--no-evaluation", "-q"] + list(extra), **kw)


def fsize_limit(kib, ignore=True):
    """preexec: a file-size limit of `kib` KiB; SIGXFSZ ignored (EFBIG) or left fatal."""
    def preexec():
        if ignore:
            adversary.ignore_xfsz()
        resource.setrlimit(resource.RLIMIT_FSIZE, (kib * 1024, kib * 1024))
    return preexec


# ---- 1: a write error (EFBIG) while the artifact is written -------------------------------
d = s.scratch("efbig")
out = os.path.join(d, "o.hdf")
s.expect("EFBIG during the artifact write: rc 1 naming the output, no crash, no temporary",
         build(out, preexec=fsize_limit(50)), 1, names=[out, "File too large"], leftovers_in=d)

# ---- 2: special files at the output path ----------------------------------------------
# Device nodes of /dev/null and /dev/full made here: a regressed epc renaming onto them
# must not damage the machine's own.
d = s.scratch("special")
for name, minor in (("null", 3), ("full", 7)):
    node = os.path.join(d, name)
    if os.geteuid() == 0:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, minor))
    else:
        os.mkfifo(node)  # without root no device node: a FIFO is the same kind of case
    kind = stat.S_IFMT(os.lstat(node).st_mode)
    s.expect(f"-o a device node like /dev/{name}: refused", build(node, timeout=30), 2,
             names=[node], leftovers_in=d, allowed=["null", "full"])
    s.check("  ... and the device node is still one", stat.S_IFMT(os.lstat(node).st_mode) == kind)
null = os.path.join(d, "null")
fifo = os.path.join(d, "fifo")
os.mkfifo(fifo)
s.expect("-o a FIFO: refused without blocking", build(fifo, timeout=30), 2, names=[fifo],
         leftovers_in=d, allowed=["null", "full", "fifo"])
sub = os.path.join(d, "folder")
os.mkdir(sub)
s.expect("-o a folder: refused", build(sub), 2, names=[sub], leftovers_in=d,
         allowed=["null", "full", "fifo", "folder"])
s.check("  ... and the folder is still empty", os.listdir(sub) == [])
sock_path = os.path.join(d, "sock")
sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
sock.bind(sock_path)
s.expect("-o a socket: refused", build(sock_path), 2, names=[sock_path], leftovers_in=d,
         allowed=["null", "full", "fifo", "folder", "sock"])
sock.close()
dangling = os.path.join(d, "dangling.hdf")
os.symlink(os.path.join(d, "nowhere", "x.hdf"), dangling)
s.expect("-o a dangling symlink: refused", build(dangling), 2, names=[dangling],
         leftovers_in=d, allowed=["null", "full", "fifo", "folder", "sock", "dangling.hdf"])
s.expect("report -o a FIFO: refused without blocking",
         s.run(["report", base, "--eval", csv_file, "-o", fifo, "--no-figures"], timeout=30), 2,
         names=[fifo], leftovers_in=d, allowed=["null", "full", "fifo", "folder", "sock", "dangling.hdf"])

# ---- 3: planted symlinks at the checkpoint's and the artifact's temporary names ----------
d = s.scratch("planted")
victim = write(os.path.join(d, "victim"), "precious\n")
out = os.path.join(d, "o.hdf")
planted = ["o.hdf.checkpoint.tmp", "o.hdf.tmp"]
for name in planted:
    os.symlink(victim, os.path.join(d, name))
r = build(out, cfg=long_config,
          extra=["--threads", "1", "--checkpoint-interval", "0.05", "--name", "db"])
s.expect("symlinks planted at the temporary names: the build succeeds", r, 0,
         leftovers_in=d, allowed=["victim", "o.hdf"] + planted)
s.check("  ... and the symlinks' target is untouched", read(victim) == b"precious\n",
        f"victim now holds {read(victim)[:40]!r}")
s.check("  ... and the artifact is the base build's", read(out) == read(base))

# A symlink at the output itself is replaced by the new file; its target is not written.
d = s.scratch("output_symlink")
victim = write(os.path.join(d, "victim"), "precious\n")
link = os.path.join(d, "o.hdf")
os.symlink(victim, link)
s.expect("-o a symlink to another file: the link is replaced", build(link), 0,
         leftovers_in=d, allowed=["victim", "o.hdf"])
s.check("  ... its target untouched, the output a regular file",
        read(victim) == b"precious\n" and not os.path.islink(link) and os.path.isfile(link))

# Two builds of the same output at once share no temporary name.
d = s.scratch("concurrent")
out = os.path.join(d, "o.hdf")
procs = [subprocess.Popen([s.epc, "build", long_config, "-o", out, "--no-evaluation", "-q",
                           "--threads", "1", "--checkpoint-interval", "0.05"],
                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True) for _ in range(2)]
errs = [p.communicate(timeout=300)[1] for p in procs]
s.check("two concurrent builds of one output both succeed, leaving only the output",
        all(p.returncode == 0 for p in procs) and sorted(os.listdir(d)) == ["o.hdf"],
        f"rcs {[p.returncode for p in procs]}, left {sorted(os.listdir(d))}, {errs}")

# ---- 9: a config entry or config file that is a folder, a FIFO or a socket ---------------
# Run in the case's folder with relative names: the messages (file:line: key ...) stay short.
d = s.scratch("inputs")
os.mkdir(os.path.join(d, "a_folder"))
os.mkfifo(os.path.join(d, "a_fifo"))


def in_d(args, **kw):
    return s.run(args, cwd=d, timeout=30, **kw)


for path in ("a_folder", "a_fifo"):
    for key in ("vehicle", "exploration"):
        lines = open(config, encoding="utf-8").read().splitlines()
        lines = [f"{key}: {path}" if ln.startswith(key + ":") else ln for ln in lines]
        cfg = write(os.path.join(d, f"{path}_{key}.yaml"), "\n".join(lines) + "\n")
        here = os.listdir(d)
        s.expect(f"config key '{key}' naming {path}: rc 2 naming file and key",
                 in_d(["build", os.path.basename(cfg), "-o", "o.hdf", "--no-evaluation", "-q"]),
                 2, names=[path, f"'{key}'"], leftovers_in=d, allowed=here)
here = os.listdir(d)
s.expect("a FIFO as the build config: rc 2 without blocking",
         in_d(["build", "a_fifo", "-o", "o.hdf", "--no-evaluation", "-q"]), 2,
         names=["a_fifo"], leftovers_in=d, allowed=here)
write(os.path.join(d, "csv_fifo_exploration.yaml"), """\
simulator: {plant: double_integrator, outer_rate: 100}
trajectories:
  - {family: csv, files: [a_fifo]}
""")
write(os.path.join(d, "csv_fifo.yaml"), open(config, encoding="utf-8").read().replace(
    os.path.join(base_dir, "tiny_exploration.yaml"), "csv_fifo_exploration.yaml"))
here = os.listdir(d)
s.expect("a FIFO named as a CSV trajectory: rc 2 naming it and its key",
         in_d(["build", "csv_fifo.yaml", "-o", "o.hdf", "--no-evaluation", "-q"]), 2,
         names=["a_fifo", "files"], leftovers_in=d, allowed=here)
here = os.listdir(d)
s.expect("report --eval a FIFO: rc 2 without blocking",
         in_d(["report", base, "--eval", "a_fifo", "-o", "rep", "--no-figures"]), 2,
         names=["a_fifo"], leftovers_in=d, allowed=here)
for path in ("a_folder", "a_fifo"):
    write(os.path.join(d, f"eval_{path}.yaml"),
          f"trajectories:\n  - {{family: csv, files: [{path}]}}\n")
    here = os.listdir(d)
    s.expect(f"an evaluation set naming {path} as its CSV: rc 2 naming it",
             in_d(["report", base, "--eval", f"eval_{path}.yaml", "-o", "rep", "--no-figures"]),
             2, names=[path, "files"], leftovers_in=d, allowed=here)
for cmd, rc in (("validate", 2), ("inspect", 2), ("merge", 2)):
    args = [cmd, "a_fifo"] + (["a_fifo", "-o", "m.hdf"] if cmd == "merge" else [])
    here = os.listdir(d)
    got, out, err = in_d(args)
    # epc validate reports on stdout; the others on stderr.
    s.expect(f"epc {cmd} of a FIFO: rc {rc} without blocking", (got, out, out + err), rc,
             names=["a_fifo"], leftovers_in=d, allowed=here)

# ---- 13: the output is an input ---------------------------------------------------------
d = s.scratch("output_is_input")
cfg = write(os.path.join(d, "cfg.yaml"), open(config, encoding="utf-8").read())
original = read(cfg)
os.symlink(cfg, os.path.join(d, "cfg_link.yaml"))
os.link(cfg, os.path.join(d, "cfg_hard.yaml"))
here = ["cfg.yaml", "cfg_link.yaml", "cfg_hard.yaml"]
for tag, out, cwd in (("the config itself", cfg, None),
                      ("./cfg.yaml", "./cfg.yaml", d),
                      ("../<folder>/cfg.yaml", os.path.join("..", os.path.basename(d),
                                                            "cfg.yaml"), d),
                      ("a symlink to the config", os.path.join(d, "cfg_link.yaml"), None),
                      ("a hard link to the config", os.path.join(d, "cfg_hard.yaml"), None)):
    r = s.run(["build", cfg, "-o", out, "--no-evaluation", "-q"], cwd=cwd)
    s.expect(f"build -o {tag}: refused", r, 2, names=[out], leftovers_in=d, allowed=here)
    s.check("  ... and the config is unchanged", read(cfg) == original)
# A file the config names (the exploration) as the output.
exploration = os.path.join(base_dir, "tiny_exploration.yaml")
before = read(exploration)
s.expect("build -o the exploration file the config names: refused",
         s.run(["build", config, "-o", exploration, "--no-evaluation", "-q"]), 2,
         names=[exploration], leftovers_in=d, allowed=here)
s.check("  ... and the exploration file is unchanged", read(exploration) == before)
s.expect("build -o X --checkpoint X --resume: refused",
         build(os.path.join(d, "x.hdf"), extra=["--checkpoint", os.path.join(d, "x.hdf"),
                                               "--resume"]), 2,
         names=[os.path.join(d, "x.hdf")], leftovers_in=d, allowed=here)
a = os.path.join(d, "a.hdf")
b = os.path.join(d, "b.hdf")
for p in (a, b):
    with open(p, "wb") as f:
        f.write(read(base))
here += ["a.hdf", "b.hdf"]
for tag, out, cwd in (("the second input", b, None), ("./a.hdf", "./a.hdf", d),
                      ("../<folder>/a.hdf", os.path.join("..", os.path.basename(d), "a.hdf"), d)):
    s.expect(f"merge -o {tag}: refused", s.run(["merge", a, b, "-o", out], cwd=cwd), 2,
             names=[out], leftovers_in=d, allowed=here)
s.check("  ... and the merge inputs are unchanged", read(a) == read(base) and read(b) == read(base))
s.expect("tune -o the config: refused",
         s.run(["tune", cfg, "--kp", "4", "--kd", "3", "-o", cfg]), 2, names=[cfg],
         leftovers_in=d, allowed=here)
wind = write(os.path.join(d, "wind.yaml"), "wind: {}\n")
here.append("wind.yaml")
s.expect("wind-field --out its config: refused",
         s.run(["wind-field", "--config", wind, "--out", wind]), 2, names=[wind],
         leftovers_in=d, allowed=here)
s.check("  ... and the wind config is unchanged", read(wind) == b"wind: {}\n")

# ---- 14: a missing output folder is found before the exploration ------------------------
d = s.scratch("missing_folder")
out = os.path.join(d, "no", "such", "o.hdf")
t0 = time.monotonic()
r = s.run(["build", long_config, "-o", out, "--no-evaluation", "-q", "--threads", "1"])
seconds = time.monotonic() - t0
s.expect("-o in a missing folder: rc 2 naming it", r, 2, names=[os.path.join(d, "no", "such")],
         leftovers_in=d)
s.check("  ... before the exploration (in well under the build's time)",
        seconds < 0.5 * long_seconds, f"{seconds:.2f} s, the build takes {long_seconds:.2f} s")
s.expect("report -o in a missing folder: rc 2 naming it",
         s.run(["report", base, "--eval", csv_file, "-o", os.path.join(d, "no", "rep"),
                "--no-figures"]), 2, names=[os.path.join(d, "no")], leftovers_in=d)
if os.geteuid() != 0:  # root writes into read-only folders
    ro = os.path.join(d, "readonly")
    os.mkdir(ro)
    os.chmod(ro, 0o555)
    s.expect("-o in a read-only folder: rc 2 naming it", build(os.path.join(ro, "o.hdf")), 2,
             names=[ro], leftovers_in=ro)
    os.chmod(ro, 0o755)
else:
    ro = os.path.join(d, "readonly")
    os.mkdir(ro)
    os.chmod(ro, 0o555)
    s.expect("-o in a read-only folder (as root): written whole", build(os.path.join(ro, "o.hdf")),
             0, leftovers_in=ro, allowed=["o.hdf"])
    os.chmod(ro, 0o755)

# ---- 15: report -o an existing file -----------------------------------------------------
d = s.scratch("report_file")
existing = write(os.path.join(d, "notes.txt"), "keep\n")
s.expect("report -o an existing file: rc 2 naming it",
         s.run(["report", base, "--eval", csv_file, "-o", existing, "--no-figures"]), 2,
         names=[existing], leftovers_in=d, allowed=["notes.txt"])
s.check("  ... and the file is unchanged", read(existing) == b"keep\n")
s.expect("report -o the artifact it reads: rc 2",
         s.run(["report", base, "--eval", csv_file, "-o", base, "--no-figures"]), 2,
         names=[base])

# ---- 16: temporaries of killed runs; a report that hits the file-size limit -------------
d = s.scratch("killed")
out = os.path.join(d, "o.hdf")
# SIGXFSZ kills the build inside a write (a checkpoint's or the artifact's): a kill -9
# at that point leaves the same temporaries.
r = s.run(["build", long_config, "-o", out, "--no-evaluation", "-q", "--threads", "1",
           "--checkpoint-interval", "0.05", "--name", "db"],
          preexec=fsize_limit(8, ignore=False))
s.check("a build killed by SIGXFSZ in a write dies of that signal",
        r[0] == -signal.SIGXFSZ, f"rc {r[0]}")
left = sorted(os.listdir(d))
s.check("  ... leaving temporaries of its pid", any(".tmp." in n for n in left), f"left {left}")
# A kill -9 in the final write leaves the artifact's temporary: one of a process that has
# exited, by the name the writer gives it.
gone = subprocess.Popen(["true"])
gone.wait()
write(os.path.join(d, "o.hdf.tmp.%d.0" % gone.pid), "half an artifact")
# A temporary of a process that still runs (this one) is not stale and stays.
live = os.path.join(d, "o.hdf.tmp.%d.live" % os.getpid())
write(live, "in use\n")
r = s.run(["build", long_config, "-o", out, "--no-evaluation", "-q", "--threads", "1",
           "--resume", "--name", "db"])
s.expect("--resume removes the dead run's temporaries and completes", r, 0, leftovers_in=d,
         allowed=["o.hdf", os.path.basename(live)])
s.check("  ... the artifact equals the uninterrupted build", read(out) == read(base))
os.unlink(live)

d = s.scratch("report_full")
rep = os.path.join(d, "rep")
s.expect("report hitting the file-size limit: rc 1 naming the report, nothing left",
         s.run(["report", base, "--eval", csv_file, "-o", rep, "--no-figures"],
               preexec=fsize_limit(4)), 1, names=[rep, "File too large"], leftovers_in=d)
# Into an existing report folder the same failure keeps the previous report whole.
r = s.run(["report", base, "--eval", csv_file, "-o", rep, "--no-figures"])
s.expect("a report writes", r, 0, leftovers_in=d, allowed=["rep"])
before = {n: read(os.path.join(rep, "ticks", n)) for n in os.listdir(os.path.join(rep, "ticks"))}
before["report.json"] = read(os.path.join(rep, "report.json"))
s.expect("a report over an existing one hitting the limit: rc 1, the old one kept",
         s.run(["report", base, "--eval", csv_file, "-o", rep, "--no-figures"],
               preexec=fsize_limit(4)), 1, names=[rep], leftovers_in=d, allowed=["rep"])
after = {n: read(os.path.join(rep, "ticks", n)) for n in os.listdir(os.path.join(rep, "ticks"))}
after["report.json"] = read(os.path.join(rep, "report.json"))
s.check("  ... the previous report's files unchanged", before == after)

# ---- 17: merged visits and Phi counts that do not fit 64 bits ---------------------------
d = s.scratch("overflow")


def near_max(column):
    def mutate(f):
        t = first_database(f)["tables"]["0"]
        v = np.array(t[column][()])
        v[0] = INT64_MAX - 10
        replace(t, column, v)
    return mutate


for column in ("visits", "phi_count"):
    a = forge(base, os.path.join(d, f"{column}_a.hdf"), near_max(column))
    b = forge(base, os.path.join(d, f"{column}_b.hdf"), near_max(column))
    out = os.path.join(d, f"{column}_merged.hdf")
    here = os.listdir(d)
    s.expect(f"merge with {column} near INT64_MAX: rc 2 naming both inputs and the dataset",
             s.run(["merge", a, b, "-o", out]), 2, names=[a, b, "tables/0/" + column],
             leftovers_in=d, allowed=here)

# Two orientations of one entry, each near INT64_MAX / 2 + 1: their sum, which pruning
# (--max-per-table) ranks entries by, must not overflow (UBSan would abort on it).


def both_orientations_half_max(f):
    t = first_database(f)["tables"]["0"]
    v = np.array(t["visits"][()])
    v[0] = v[1] = INT64_MAX // 2 + 1
    replace(t, "visits", v)


a = forge(base, os.path.join(d, "halves.hdf"), both_orientations_half_max)
out = os.path.join(d, "halves_pruned.hdf")
s.expect("merge --max-per-table 1 of an entry whose orientations sum past INT64_MAX",
         s.run(["merge", a, base, "-o", out, "--max-per-table", "1"]), 0)

s.finish()
