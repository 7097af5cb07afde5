"""epc.explore, the exploration layer of `epc build`: for the small config (no refinement, byte
budget or inner loop) its tables are the bytes of the CLI's build, whatever the thread count,
and the artifact it writes is read by the CLI."""
import json

import numpy as np
import pytest

import epc
from conftest import CONFIG, run_cli
from test_query import FIELDS


def test_explore_equals_epc_build_tables(artifact_path, tmp_path):
    out = tmp_path / "explored.h5"
    db = epc.explore(str(CONFIG), threads=2, output=str(out))
    cli = epc.load(artifact_path)[0]
    assert db.name == cli.name and db.problem_hash == cli.problem_hash
    assert len(db.tables) == len(cli.tables)
    for a, b in zip(db.tables, cli.tables):
        for name in FIELDS + ["witness_theta", "witness_bounds"]:
            x, y = getattr(a, name), getattr(b, name)
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name
    # The written artifact: the CLI reads it and sees the same tables.
    mine = json.loads(run_cli("inspect", out, "--json").stdout)["databases"][0]
    theirs = json.loads(run_cli("inspect", artifact_path, "--json").stdout)["databases"][0]
    assert mine["tables"] == theirs["tables"]
    assert mine["top_transitions"] == theirs["top_transitions"]
    assert epc.load(out)[0].info()["tables"] == theirs["tables"]
    # The recorded plant and feedforward: a flight under it is the CLI database's flight.
    a = epc.simulate(str(CONFIG), database=db, duration=3.0)
    b = epc.simulate(str(CONFIG), database=cli, duration=3.0)
    np.testing.assert_array_equal(a["log"]["command"], b["log"]["command"])


def test_explore_errors(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("vehicle: missing.yaml\n")
    r = run_cli("build", cfg, "-o", tmp_path / "x.h5", check=False)
    assert r.returncode == 2
    expected = r.stderr.strip().splitlines()[-1].removeprefix("epc: ")
    with pytest.raises(epc.EpcError) as e:
        epc.explore(str(cfg))
    assert str(e.value) == expected
    with pytest.raises(ValueError, match="threads"):
        epc.explore(str(CONFIG), threads=0)
