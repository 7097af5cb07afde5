"""epc.simulate against `epc simulate`: the same flight (circle, line, plants, seeds) under a
database and under the exact MPC gives the figures the CLI prints, and the tick log adds up to
them."""
import re

import numpy as np
import pytest

import epc
from conftest import CONFIG, SOURCE, run_cli


def cli_figures(*args):
    """The figures `epc simulate CONFIG ARGS...` prints, as strings keyed by name."""
    out = run_cli("simulate", CONFIG, *args).stdout
    f = {}
    m = re.search(r"plant\s+(.+)", out)
    f["plant"] = m.group(1).strip()
    if m := re.search(r"queries\s+(\d+)\s+from the database (\d+) \(([\d.]+)%\)\s+fallback (\d+)",
                      out):
        f["queries"], f["hits"], f["coverage"], f["fallbacks"] = m.groups()
        m = re.search(r"candidates/hit\s+mean (\S+)\s+p99 (\S+)", out)
        f["mean_candidates"], f["p99_candidates"] = m.groups()
    else:
        m = re.search(r"ticks\s+(\d+)\s+QP failures (\d+)\s+QP iterations (\d+)", out)
        f["ticks"], f["qp_failures"], f["qp_iterations"] = m.groups()
        f["active_sets"] = re.search(r"active sets\s+(\d+)", out).group(1)
        f["saturated_steps"] = re.search(r"saturated steps\s+(\d+)", out).group(1)
    f["tracking_rms"] = re.search(r"tracking rms \[m\]\s+(\S+)", out).group(1)
    f["max_abs_velocity"] = re.search(r"max \|v\| \[m/s\]\s+x (\S+)\s+y (\S+)\s+z (\S+)",
                                      out).groups()
    return f


def check_log_adds_up(r):
    log = r["log"]
    n = len(log["t"])
    assert n == r["queries"]
    for key in ("status", "candidates", "latency_us", "violation"):
        assert log[key].shape == (n,), key
    for key in ("position", "reference", "velocity", "command"):
        assert log[key].shape == (n, 3), key
    assert log["controllers"].shape[0] == n
    hits = log["status"] == int(epc.QueryStatus.DATABASE)
    assert hits.sum() == r["hits"]
    assert (log["status"] == int(epc.QueryStatus.FALLBACK)).sum() == r["fallbacks"]
    # A tick answered from the database used a stored controller in every block.
    assert (log["controllers"][hits] >= 0).all()
    rms = np.sqrt(np.mean(np.sum((log["position"] - log["reference"]) ** 2, axis=1)))
    assert rms == pytest.approx(r["tracking_rms"], rel=1e-12)
    np.testing.assert_allclose(np.abs(log["velocity"]).max(axis=0), r["max_abs_velocity"],
                               rtol=0, atol=0)
    assert np.all(np.diff(log["t"]) > 0)


@pytest.mark.parametrize("args", [
    {"duration": 6.0},
    {"duration": 5.0, "radius": 3.0, "speed": 4.0, "seed": 7},
    {"duration": 5.0, "trajectory": "line", "length": 6.0, "segment_time": 1.0,
     "plant": "double_integrator"},
])
def test_database_flight_equals_epc_simulate(artifact_path, args):
    cli = []
    for k, v in args.items():
        cli += ["--" + k.replace("_", "-"), str(v)]
    expected = cli_figures("--database", artifact_path, *cli)
    # From the path and from a loaded Database: the same flight.
    for database in (str(artifact_path), epc.load(artifact_path)[0]):
        r = epc.simulate(str(CONFIG), database=database, **args)
        assert r["controller"] == "database"
        assert r["plant"] == expected["plant"]
        assert str(r["queries"]) == expected["queries"]
        assert str(r["hits"]) == expected["hits"]
        assert f"{100 * r['coverage']:.3f}" == expected["coverage"]
        assert str(r["fallbacks"]) == expected["fallbacks"]
        assert f"{r['mean_candidates']:.2f}" == expected["mean_candidates"]
        assert f"{r['p99_candidates']:.0f}" == expected["p99_candidates"]
        assert f"{r['tracking_rms']:.4f}" == expected["tracking_rms"]
        assert tuple(f"{v:.4f}" for v in r["max_abs_velocity"]) == expected["max_abs_velocity"]
        check_log_adds_up(r)


@pytest.mark.parametrize("args", [
    {"duration": 6.0},
    {"duration": 4.0, "trajectory": "line", "seed": 3},
])
def test_exact_mpc_flight_equals_epc_simulate(args):
    cli = []
    for k, v in args.items():
        cli += ["--" + k.replace("_", "-"), str(v)]
    expected = cli_figures(*cli)
    r = epc.simulate(str(CONFIG), **args)
    assert r["controller"] == "exact MPC"
    assert r["plant"] == expected["plant"]
    for key in ("ticks", "qp_failures", "qp_iterations", "active_sets", "saturated_steps"):
        assert str(r[key]) == expected[key], key
    assert f"{r['tracking_rms']:.4f}" == expected["tracking_rms"]
    assert tuple(f"{v:.4f}" for v in r["max_abs_velocity"]) == expected["max_abs_velocity"]


def test_csv_reference_flight(artifact_path):
    csv = SOURCE / "datasets" / "trajectories" / "synthetic_flight_20hz.csv"
    db = epc.load(artifact_path)[0]
    r = epc.simulate(str(CONFIG), database=db, reference=str(csv))
    check_log_adds_up(r)
    log = r["log"]
    assert log["name"] == str(csv)
    # The file's 401 samples at 20 Hz: 20 s, flown at the 100 Hz control rate.
    assert len(log["t"]) == pytest.approx(20.0 * r["rate_hz"], abs=2)
    # The reference the log records follows the file's positions (smoothed).
    first = np.loadtxt(csv, delimiter=",", comments="#", skiprows=4, max_rows=1)
    np.testing.assert_allclose(log["reference"][0], first[1:4], atol=0.05)
    exact = epc.simulate(str(CONFIG), reference=str(csv))
    assert exact["ticks"] == len(log["t"])
    # The database answers most ticks with the exact MPC's command: the same tracking.
    assert r["coverage"] > 0.9
    assert r["tracking_rms"] == pytest.approx(exact["tracking_rms"], rel=0.05)
