"""epc.build and epc.merge are `epc build` and `epc merge` without a subprocess: the same
artifact bytes for ci_small (both under one SOURCE_DATE_EPOCH, the artifact's only
time-dependent bytes), the same figures, and the CLI's messages as EpcError for input they
refuse."""
import os
import subprocess

import h5py
import pytest

import epc
from conftest import CLI, CONFIG

EPOCH = "1700000000"


@pytest.fixture
def fixed_epoch(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)


def cli_build(*args):
    env = dict(os.environ, SOURCE_DATE_EPOCH=EPOCH)
    return subprocess.run([CLI, "build", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_python_build_writes_the_cli_bytes(tmp_path, fixed_epoch):
    cli_out = tmp_path / "cli.h5"
    r = cli_build(CONFIG, "-o", cli_out, "--threads", "2")
    assert r.returncode == 0, r.stderr
    py_out = tmp_path / "py.h5"
    result = epc.build(CONFIG, py_out, threads=1)
    assert py_out.read_bytes() == cli_out.read_bytes()
    # The figures returned are the ones the CLI printed and the artifact holds.
    assert result["output"] == str(py_out)
    assert result["evaluated"]
    coverage = result["evaluation"]["coverage"]
    assert f"coverage            {100.0 * coverage:.3f}%" in r.stdout
    with h5py.File(py_out, "r") as f:
        names = list(f["databases"])
        assert names == [result["name"]]
    db = epc.load(py_out)[result["name"]]
    assert [t.entries for t in db.tables] == result["controllers"]
    assert result["statistics"]["evaluation.coverage"] == coverage


def test_no_evaluation_is_the_cli_no_evaluation(tmp_path, fixed_epoch):
    cli_out = tmp_path / "cli.h5"
    r = cli_build(CONFIG, "-o", cli_out, "--threads", "1", "--no-evaluation", "--seed", "3")
    assert r.returncode == 0, r.stderr
    py_out = tmp_path / "py.h5"
    result = epc.build(CONFIG, py_out, threads=2, seed=3, evaluate=False)
    assert not result["evaluated"] and result["evaluation"] is None
    assert "evaluation.coverage" not in result["statistics"]
    assert py_out.read_bytes() == cli_out.read_bytes()


def cli_message(*args):
    r = cli_build(*args)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    for prefix in ("epc build: ", "epc: "):
        if line.startswith(prefix):
            return line[len(prefix):]
    raise AssertionError(line)


@pytest.mark.parametrize("case", ["shard", "name", "from", "resume", "output_is_input"])
def test_bad_input_raises_the_cli_message(tmp_path, case):
    out = tmp_path / "db.h5"
    cli_args = {
        "shard": ["--shard", "3/2"],
        "name": ["--name", "bad/name"],
        "from": ["--from", CONFIG],
        "resume": ["--resume", "--checkpoint", tmp_path / "damaged.ckpt"],
        "output_is_input": [],
    }[case]
    kwargs = {
        "shard": dict(shard="3/2"),
        "name": dict(name="bad/name"),
        "from": dict(grow_from=CONFIG),
        "resume": dict(resume=True, checkpoint=tmp_path / "damaged.ckpt"),
        "output_is_input": {},
    }[case]
    (tmp_path / "damaged.ckpt").write_text("not a checkpoint\n")
    target = CONFIG if case == "output_is_input" else out
    expected = cli_message(CONFIG, "-o", target, *cli_args)
    with pytest.raises(epc.EpcError) as e:
        epc.build(CONFIG, target, **kwargs)
    assert str(e.value) == expected
    assert expected  # the CLI said why


def test_a_config_that_does_not_load_raises_its_config_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: nowhere.yaml\n")
    expected = cli_message(bad, "-o", tmp_path / "db.h5")
    with pytest.raises(epc.EpcError) as e:
        epc.build(bad, tmp_path / "db.h5")
    assert str(e.value) == expected


def cli_merge(*args):
    env = dict(os.environ, SOURCE_DATE_EPOCH=EPOCH)
    return subprocess.run([CLI, "merge", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_python_merge_writes_the_cli_bytes(tmp_path, fixed_epoch):
    shards = []
    for i in range(2):
        shard = tmp_path / f"shard{i}.h5"
        epc.build(CONFIG, shard, threads=1, shard=f"{i}/2", evaluate=False)
        shards.append(shard)
    r = cli_merge(*shards, "-o", tmp_path / "cli.h5", "--max-per-table", "40")
    assert r.returncode == 0, r.stderr
    result = epc.merge(shards, tmp_path / "py.h5", max_per_table=40)
    assert (tmp_path / "py.h5").read_bytes() == (tmp_path / "cli.h5").read_bytes()
    assert result["inputs"] == 2
    for name, n in result["controllers"].items():
        assert f"database '{name}', {n} controllers from 2 inputs" in r.stdout
        db = epc.load(tmp_path / "py.h5")[name]
        assert sum(t.entries for t in db.tables) == n <= 40 * len(db.tables)


def test_merge_refuses_with_the_cli_message(tmp_path, artifact_path):
    r = cli_merge(artifact_path, artifact_path, "-o", artifact_path)
    assert r.returncode == 2
    expected = r.stderr.strip().splitlines()[-1][len("epc merge: "):]
    with pytest.raises(epc.EpcError) as e:
        epc.merge([artifact_path, artifact_path], artifact_path)
    assert str(e.value) == expected and expected
