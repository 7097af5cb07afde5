"""Shared pieces of the adversarial suite: run the epc CLI on hostile input, forge artifacts
whose digests, problem hashes and header are recomputed (so only the semantic checks can
catch them), and count the cases.

Each test_*.py in this folder is one CTest entry (tests/adversarial/CMakeLists.txt), called
as `python3 test_X.py EPC SOURCE_DIR WORK_DIR`. A case passes or fails on its own; the script
prints one line per case and closes with 'N passed, N failed', exiting 1 on any failure.
"""
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "schema"))
import inspect_artifact as ia  # noqa: E402  (the independent reader's digests and hashes)


class Suite:
    """Argument parsing, a scratch folder per case, and the pass/fail count."""

    def __init__(self):
        if len(sys.argv) != 4:
            sys.exit(f"usage: {sys.argv[0]} EPC SOURCE_DIR WORK_DIR")
        self.epc = os.path.abspath(sys.argv[1])
        self.src = os.path.abspath(sys.argv[2])
        self.work = os.path.abspath(sys.argv[3])
        shutil.rmtree(self.work, ignore_errors=True)
        os.makedirs(self.work)
        self.passed = 0
        self.failed = 0

    def path(self, *parts):
        return os.path.join(self.src, *parts)

    def scratch(self, name):
        """An empty folder for one case."""
        d = os.path.join(self.work, name)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        return d

    def run(self, args, timeout=120, cwd=None, env=None, preexec=None):
        """epc ARGS; returns (rc, stdout, stderr). A timeout is rc -1 and a failure."""
        try:
            p = subprocess.run([self.epc] + [str(a) for a in args], capture_output=True,
                               text=True, timeout=timeout, cwd=cwd, env=env,
                               preexec_fn=preexec, stdin=subprocess.DEVNULL)
            return p.returncode, p.stdout, p.stderr
        except subprocess.TimeoutExpired as e:
            out = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else ""
            err = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else ""
            return -1, out, err + f"\n(timed out after {timeout} s)"

    def check(self, name, ok, detail=""):
        if ok:
            self.passed += 1
            print(f"PASS: {name}")
        else:
            self.failed += 1
            print(f"FAIL: {name}" + (f"\n    {detail}" if detail else ""))
        sys.stdout.flush()
        return ok

    def expect(self, name, result, rc, names=(), leftovers_in=None, allowed=()):
        """A CLI result: exit code rc (a list allows several), stderr naming each string of
        `names` (the file, field or dataset) and printing no raw exception text or
        300-digit number, no crash (rc < 128, no signal), and -- with leftovers_in -- nothing
        in that folder but `allowed`."""
        got, out, err = result
        rcs = rc if isinstance(rc, (list, tuple)) else [rc]
        problems = []
        if got not in rcs:
            problems.append(f"exit code {got}, expected {rcs}")
        if got < 0 or got >= 128:
            problems.append(f"crashed or killed (rc {got})")
        for n in names:
            if n not in err:
                problems.append(f"stderr does not name '{n}'")
        for raw in ("terminate called", "what():", "basic_filebuf", "filesystem error",
                    "std::bad_alloc", "Segmentation", "AddressSanitizer", "runtime error:"):
            if raw in err:
                problems.append(f"stderr shows raw '{raw}'")
        if re.search(r"[0-9][0-9.]{39,}", err):
            problems.append("stderr prints a number of more than 40 characters")
        if leftovers_in is not None:
            extra = sorted(set(os.listdir(leftovers_in)) - set(allowed))
            if extra:
                problems.append(f"left behind in {leftovers_in}: {extra}")
        detail = "; ".join(problems)
        if problems:
            detail += "\n    stderr: " + err.strip().replace("\n", "\n    | ")[-1500:]
        return self.check(name, not problems, detail)

    def finish(self):
        print(f"{self.passed} passed, {self.failed} failed")
        sys.exit(1 if self.failed else 0)


def ignore_xfsz():
    """preexec for a child that should see EFBIG (not be killed) past its file-size limit."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


# ---- forged artifacts -------------------------------------------------------------------

def _schema():
    with open(ia.SCHEMA, encoding="utf-8") as f:
        return json.load(f)


def reseal(path):
    """Recompute every dataset digest, every problem hash and the user-block header of the
    artifact at `path` in place, as a forger with the schema would."""
    schema = _schema()
    with h5py.File(path, "r+") as f:
        for name in (n.decode() for n in f.attrs["databases"]):
            db = f["databases"][name]
            roots = {"database": [db],
                     "table": [db["tables"][t] for t in sorted(db["tables"], key=int)]}
            for spec in schema["datasets"]:
                for root in roots[spec["scope"]]:
                    if spec["path"] not in root:
                        continue
                    ds = root[spec["path"]]
                    ds.attrs["digest"] = np.bytes_(ia.dataset_digest(ds, spec["dtype"]))
            db.attrs["problem_hash"] = np.bytes_(ia.problem_hash(db))
    ub = schema["user_block"]
    with open(path, "r+b") as f:
        raw = bytearray(f.read())
        block = ub["size"]
        struct.pack_into("<Q", raw, 16, len(raw))
        struct.pack_into("<Q", raw, 24, int(ia.fnv_hex(bytes(raw[block:])), 16))
        struct.pack_into("<Q", raw, 32, int(ia.fnv_hex(bytes(raw[:32])), 16))
        f.seek(0)
        f.write(raw)
    assert ia.check_header(bytes(raw), schema) is None


def forge(src, dst, mutate):
    """Copy artifact `src` to `dst`, call mutate(h5py.File) on the copy, then reseal it.
    mutate may replace a dataset with `replace(group, name, values)`."""
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        mutate(f)
    reseal(dst)
    return dst


def replace(group, name, values):
    """Replace dataset group[name] by `values` (same dtype, any shape), keeping its attrs."""
    old = group[name]
    attrs = dict(old.attrs)
    dtype = old.dtype
    del group[name]
    ds = group.create_dataset(name, data=np.asarray(values, dtype=dtype))
    for k, v in attrs.items():
        ds.attrs[k] = v
    return ds


def first_database(f):
    return f["databases"][f.attrs["databases"][0].decode()]
