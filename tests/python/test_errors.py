"""Errors from Python carry the CLI's messages: a file the loader refuses (`epc inspect`), a
bad config or artifact (`epc simulate`), and `epc validate`'s report, for good, damaged,
missing and misconfigured inputs, equal to its --json document."""
import json
import shutil

import pytest

import epc
from conftest import CONFIG, run_cli


def cli_error(prefix, *args):
    r = run_cli(*args, check=False)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith(prefix), line
    return line[len(prefix):]


@pytest.fixture
def broken_files(artifact_path, tmp_path):
    data = artifact_path.read_bytes()
    files = {}
    files["missing"] = tmp_path / "missing.h5"
    files["text"] = tmp_path / "notes.h5"
    files["text"].write_text("not an artifact\n")
    files["truncated"] = tmp_path / "truncated.h5"
    files["truncated"].write_bytes(data[: len(data) // 2])
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0xFF
    files["flipped"] = tmp_path / "flipped.h5"
    files["flipped"].write_bytes(bytes(flipped))
    return files


def test_load_errors_carry_the_loader_message(broken_files):
    for kind, path in broken_files.items():
        expected = cli_error("epc inspect: ", "inspect", path)
        with pytest.raises(epc.EpcError) as e:
            epc.load(str(path))
        assert str(e.value) == expected, kind
        assert str(path) in str(e.value), kind
    assert issubclass(epc.EpcError, RuntimeError)


def test_simulate_errors_carry_the_cli_message(artifact_path, broken_files, tmp_path):
    # A database file that does not load.
    bad = broken_files["text"]
    expected = cli_error("epc simulate: ", "simulate", CONFIG, "--database", bad)
    with pytest.raises(epc.EpcError) as e:
        epc.simulate(str(CONFIG), database=str(bad))
    assert str(e.value) == expected
    # A config with an unknown key: the ConfigError naming file, line and key.
    cfg = tmp_path / "bad.yaml"
    text = CONFIG.read_text().replace("vehicle:", "vehicel:")
    for name in ("vehicles", "problems", "explorations", "evaluation"):
        text = text.replace(f"../{name}/", f"{CONFIG.parent.parent}/{name}/")
    cfg.write_text(text)
    expected = cli_error("epc: ", "simulate", cfg)
    assert "vehicel" in expected or "vehicle" in expected
    with pytest.raises(epc.EpcError) as e:
        epc.simulate(str(cfg))
    assert str(e.value) == expected
    # Bad option values: ValueError naming the option.
    with pytest.raises(ValueError, match="trajectory: expected 'circle' or 'line', got 'spiral'"):
        epc.simulate(str(CONFIG), trajectory="spiral")
    with pytest.raises(ValueError, match="plant: expected rigid_body or double_integrator"):
        epc.simulate(str(CONFIG), plant="boat")
    # A CSV reference that cannot be used: its file and line.
    csv = tmp_path / "bad.csv"
    csv.write_text("t,px,py,pz\n0,0,0,1\n0.1,abc,0,1\n0.2,0,0,1\n0.3,0,0,1\n")
    with pytest.raises(epc.EpcError, match=r"bad\.csv:3:.*'px'"):
        epc.simulate(str(CONFIG), reference=str(csv))


def test_validate_equals_epc_validate_json(artifact_path, broken_files, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text("vehicle: nope.yaml\n")
    cases = [
        (artifact_path, CONFIG, 5, 5),
        (artifact_path, other, 10, 0),
        (broken_files["missing"], None, 10, 0),
        (broken_files["text"], None, 10, 0),
        (broken_files["truncated"], None, 10, 0),
        (broken_files["flipped"], None, 10, 0),
    ]
    verdicts = set()
    for path, config, samples, seed in cases:
        args = ["validate", path, "--json", "--samples", samples, "--seed", seed]
        if config is not None:
            args += ["--config", config]
        r = run_cli(*args, check=False)
        expected = json.loads(r.stdout)
        got = epc.validate(str(path), config=None if config is None else str(config),
                           samples=samples, seed=seed)
        assert got == expected, (path, config)
        assert got["exit_code"] == r.returncode
        verdicts.add(got["verdict"])
    assert verdicts == {"valid", "invalid", "unusable"}
