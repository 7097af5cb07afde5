"""Shared fixtures of the Python module's tests: the epc CLI, the C++ query program and a
small database built by the CLI (datasets/configs/ci_small.yaml). The paths come from the
environment CTest sets (tests/python/CMakeLists.txt); a missing one fails the test."""
import os
import pathlib
import subprocess

import numpy as np
import pytest

SOURCE = pathlib.Path(os.environ["EPC_SOURCE_DIR"])
CLI = os.environ["EPC_CLI"]
QUERY_TRUTH = os.environ["EPC_QUERY_TRUTH"]
CONFIG = SOURCE / "datasets" / "configs" / "ci_small.yaml"


def run_cli(*args, check=True):
    """Runs `epc ARGS...`; returns the CompletedProcess (text)."""
    r = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"epc {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr}")
    return r


@pytest.fixture(scope="session")
def artifact_path(tmp_path_factory):
    """The small test database, built by `epc build` (fixed timestamp): the one the CTest
    fixture Python.BuildDatabase wrote (EPC_TEST_ARTIFACT), or a new one."""
    shared = os.environ.get("EPC_TEST_ARTIFACT")
    if shared:
        assert pathlib.Path(shared).is_file(), f"{shared}: not built (Python.BuildDatabase)"
        return pathlib.Path(shared)
    out = tmp_path_factory.mktemp("db") / "db.h5"
    env = dict(os.environ, SOURCE_DATE_EPOCH="1700000000")
    r = subprocess.run([CLI, "build", str(CONFIG), "-o", str(out), "--threads", "1", "-q"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    return out


def recorded_ticks(db, copies, noise, seed=0):
    """Parameter sequences from recorded ticks: the witness parameters of every table (the
    ticks at which the exploration stored each controller), interleaved across tables, then
    `copies` more passes with relative noise `noise` on the references and c so that some
    ticks leave every stored region (fallbacks) and the Markov state changes."""
    import epc

    rows = [epc.witness_parameters(t) for t in db.tables if t.entries > 0]
    base = np.vstack(rows)
    order = np.argsort(np.concatenate([np.arange(len(r)) for r in rows]), kind="stable")
    base = base[order]
    rng = np.random.default_rng(seed)
    theta = db.theta_size
    out = [base]
    for _ in range(copies):
        x = base.copy()
        scale = np.maximum(np.abs(x[:, :theta]), 1e-2)
        x[:, :theta] += noise * scale * rng.standard_normal(x[:, :theta].shape)
        out.append(x[rng.permutation(len(x))])
    return np.ascontiguousarray(np.vstack(out))


def cpp_queries(artifact, params, work, passes=0):
    """query_truth on `params` (K, P): dict of u, status, candidates_checked, blocks_hit,
    controllers, and ns_per_query when passes > 0."""
    import epc

    db = epc.load(artifact)[0]
    K = len(params)
    pin, pout = work / "params.bin", work / "out.bin"
    params.astype(np.float64).tofile(pin)
    cmd = [QUERY_TRUTH, str(artifact), str(pin), str(pout)]
    if passes:
        cmd += ["--passes", str(passes)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    raw = pout.read_bytes()
    nu, B = db.nu, db.blocks
    u = np.frombuffer(raw, dtype=np.float64, count=K * nu).reshape(K, nu)
    ints = np.frombuffer(raw, dtype=np.int32, offset=K * nu * 8)
    assert ints.size == K * (3 + B)
    out = {
        "u": u,
        "status": ints[:K],
        "candidates_checked": ints[K:2 * K],
        "blocks_hit": ints[2 * K:3 * K],
        "controllers": ints[3 * K:].reshape(K, B),
    }
    if passes:
        out["ns_per_query"] = float(r.stdout.split()[1])
    return out
