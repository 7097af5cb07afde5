"""epc.experiment against `epc experiment`: the same flights (exact MPC, database, PD) give the
tables the CLI prints (all but the wall-clock column of the last) and the time series its --csv
writes; errors carry its messages."""
import csv

import numpy as np
import pytest

import epc
from conftest import SOURCE, run_cli

DATA = SOURCE / "datasets"


def experiment_file(tmp_path, database_line=""):
    f = tmp_path / "exp.yaml"
    f.write_text(f"""title: "circle and step"
vehicle: {DATA}/vehicles/hexarotor.yaml
simulator: {{physics_rate: 1000, inner_rate: 200, outer_rate: 100, max_tilt: 1.0,
  attitude_kp: [900, 900, 100], attitude_kd: [48, 48, 16]}}
references:
  - name: circle
    trajectory:
      - {{family: circle, count: 1, seed: 1, radius: 1.5, speed: 1.5, height: 1, duration: 3}}
    duration: 3
  - name: step
    step: {{from: [0, 0, 1], to: [1, 0, 1], at: 0.5}}
    duration: 2
controllers:
  - id: mpc
    name: exact MPC
    kind: mpc
    problem: {DATA}/problems/outer_loop.yaml
  - id: db
    name: database
    kind: epc
    problem: {DATA}/problems/outer_loop.yaml
{database_line}  - id: pd
    name: PD
    kind: pd
    kp: [6, 6, 6]
    kd: [4, 4, 4]
""")
    return f


def untimed(table):
    """The tables without the last one's per-tick wall times (tick med, tick p99)."""
    lines = table.splitlines()
    cut = next(i for i, line in enumerate(lines) if "tick med" in line)
    return lines[:cut - 1]


def test_experiment_equals_epc_experiment(artifact_path, tmp_path):
    f = experiment_file(tmp_path)
    out = tmp_path / "csv"
    cli = run_cli("experiment", f, "--database", f"db={artifact_path}", "--csv", out).stdout
    r = epc.experiment(str(f), {"db": str(artifact_path)})
    assert r["table"].splitlines()[:3] == cli.splitlines()[:3]
    assert untimed(r["table"]) == untimed(cli)
    assert len(r["flights"]) == 6
    files = sorted(out.glob("*.csv"))
    assert len(files) == 6
    for fl in r["flights"]:
        slug = lambda s: "".join(c if c.isalnum() else "_" for c in s)  # noqa: E731
        with open(out / f"{slug(fl['controller'])}__{slug(fl['reference'])}.csv") as fh:
            rows = list(csv.reader(fh))[1:]
        assert len(rows) == len(fl["t"]) == fl["ticks"]
        for k in (0, len(rows) // 2, len(rows) - 1):
            mine = [f"{fl['t'][k]:.4f}"] + [f"{v:.6f}" for v in (
                *fl["position"][k], *fl["reference_position"][k], fl["roll"][k],
                fl["pitch"][k], fl["yaw"][k])]
            assert mine == rows[k]
        st = fl["stats"]
        assert st["ticks"] == fl["ticks"] and len(st["tick_us"]) == fl["ticks"]
        if fl["controller"] == "exact MPC":
            assert st["qp_solves"] == fl["ticks"]
        if fl["controller"] == "database":
            assert st["hits"] + st["fallbacks"] == fl["ticks"] and st["hits"] > 0
    # The database's flights equal the exact MPC's wherever it answered (max |u - u_QP|).
    db = [fl for fl in r["flights"] if fl["controller"] == "database"]
    assert all(fl["stats"]["max_deviation"] < 1e-6 for fl in db)
    np.testing.assert_allclose(db[0]["position"][-1], r["flights"][0]["position"][-1], atol=0.05)


def test_experiment_errors(artifact_path, tmp_path):
    f = experiment_file(tmp_path, f"    database: {tmp_path}/none.h5\n")
    r = run_cli("experiment", f, check=False)
    assert r.returncode == 2
    expected = r.stderr.strip().splitlines()[-1].removeprefix("epc experiment: ")
    with pytest.raises(epc.EpcError) as e:
        epc.experiment(str(f))
    assert str(e.value) == expected
    bad = tmp_path / "bad.yaml"
    bad.write_text(experiment_file(tmp_path).read_text().replace("kind: pd", "kind: lqr"))
    r = run_cli("experiment", bad, check=False)
    expected = r.stderr.strip().splitlines()[-1].removeprefix("epc experiment: ")
    with pytest.raises(epc.EpcError) as e:
        epc.experiment(str(bad))
    assert str(e.value) == expected
    with pytest.raises(ValueError, match="kind mpc, not epc"):
        epc.experiment(str(experiment_file(tmp_path)), {"mpc": str(artifact_path)})
