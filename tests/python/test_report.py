"""epc.report against `epc report --no-figures`: the same replay of the evaluation set gives
the run's summary, Markov figures, miss explanations and per-trajectory figures of
report.json (all but the wall-clock latencies), for several strategies and plants; errors carry
the CLI's messages."""
import json

import pytest

import epc
from conftest import CONFIG, SOURCE, run_cli

EVAL = SOURCE / "datasets" / "evaluation" / "ci_small.yaml"
TIMED = {"query_latency_us"}


def untimed(figures):
    out = {k: v for k, v in figures.items() if k not in TIMED}
    if "miss_cost" in out:
        out["miss_cost"] = {k: v for k, v in out["miss_cost"].items() if k not in TIMED}
    return out


@pytest.mark.parametrize("options", [{}, {"strategy": "scan"}, {"strategy": "last-use"},
                                     {"config": CONFIG}])
def test_report_equals_epc_report(artifact_path, tmp_path, options):
    args = ["report", artifact_path, "--eval", EVAL, "-o", tmp_path / "rep", "--no-figures"]
    for k, v in options.items():
        args += ["--" + k, v]
    run_cli(*args)
    doc = json.loads((tmp_path / "rep" / "report.json").read_text())
    run = doc["runs"][0]
    r = epc.report(str(artifact_path), str(EVAL), **{k: str(v) for k, v in options.items()})
    assert r["plant"] == doc["plant"]
    assert r["database"] == run["database"] and r["model"] == run["model"]
    summary = dict(run["summary"])
    assert summary.pop("controllers") == r["controllers"]
    summary.pop("candidate_budget")
    assert untimed(r["summary"]) == untimed(summary)
    assert r["markov"] == run["markov"]
    assert r["misses"] == run["misses"]
    assert len(r["trajectories"]) == len(run["trajectories"]) == len(r["logs"])
    for mine, theirs, log in zip(r["trajectories"], run["trajectories"], r["logs"]):
        theirs = {k: v for k, v in theirs.items() if k not in ("ticks_file", "controllers",
                                                                  "inner_loop")}
        assert untimed(mine) == untimed(theirs)
        assert len(log["t"]) == mine["queries"]
        assert (log["status"] == 0).sum() == mine["hits"]
    assert r["summary"]["queries"] == sum(len(log["t"]) for log in r["logs"])


def test_report_on_csv_sets_equals_epc_report(artifact_path, tmp_path):
    # One reference CSV and a folder of them are evaluation sets too, as for `--eval`.
    for i, ev in enumerate([SOURCE / "datasets" / "trajectories" / "synthetic_flight_20hz.csv",
                            SOURCE / "datasets" / "trajectories"]):
        out = tmp_path / f"rep{i}"
        run_cli("report", artifact_path, "--eval", ev, "-o", out, "--no-figures")
        run = json.loads((out / "report.json").read_text())["runs"][0]
        r = epc.report(str(artifact_path), str(ev))
        assert r["evaluation"] == str(ev)
        summary = dict(run["summary"])
        assert summary.pop("controllers") == r["controllers"]
        summary.pop("candidate_budget")
        assert untimed(r["summary"]) == untimed(summary)
        assert r["misses"] == run["misses"]
        assert len(r["logs"]) == len(run["trajectories"])


def test_report_errors(artifact_path, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    r = run_cli("report", bad, "--eval", EVAL, "-o", tmp_path / "out", check=False)
    assert r.returncode == 2
    expected = r.stderr.strip().splitlines()[-1].removeprefix("epc report: ")
    with pytest.raises(epc.EpcError) as e:
        epc.report(str(bad), str(EVAL))
    assert str(e.value) == expected
    broken = tmp_path / "broken.yaml"
    broken.write_text("families: 3\n")
    r = run_cli("report", artifact_path, "--eval", broken, "-o", tmp_path / "out2", check=False)
    assert r.returncode == 2
    expected = r.stderr.strip().splitlines()[-1].removeprefix("epc: ")
    with pytest.raises(epc.EpcError) as e:
        epc.report(str(artifact_path), str(broken))
    assert str(e.value) == expected
    with pytest.raises(ValueError, match="strategy: expected"):
        epc.report(str(artifact_path), str(EVAL), strategy="fast")
    with pytest.raises(epc.EpcError, match="nope"):
        epc.report(str(artifact_path), str(EVAL), name="nope")


GROWTH_TIMED = {"worker_us_per_miss", "worker_us_per_snapshot"}


def test_report_grown_and_compared_equal_epc_report(artifact_path, tmp_path):
    # Growth in flight from empty with anticipation, and a second strategy side by side: the
    # runs of report.json, the growth figures (all but the worker's wall time) included.
    grow = ["--grow", "--from-empty", "--anticipate", "4", "--perturb", "2", "--perturb-sigma",
            "0.2"]
    run_cli("report", artifact_path, "--eval", EVAL, "-o", tmp_path / "g", "--no-figures", *grow)
    doc = json.loads((tmp_path / "g" / "report.json").read_text())["runs"][0]
    r = epc.report(str(artifact_path), str(EVAL), grow=True, from_empty=True, anticipate=4,
                   perturb=2, perturb_sigma=[0.2])
    assert r["misses"] is None and r["comparison"] is None
    mine = {k: v for k, v in r["growth"].items() if k not in GROWTH_TIMED}
    theirs = {k: v for k, v in doc["growth"].items() if k not in GROWTH_TIMED}
    assert mine == theirs and mine["anticipate"] == 4 and mine["anticipated_added"] > 0
    assert r["summary"]["hits"] == doc["summary"]["hits"]
    assert r["controllers"] == doc["summary"]["controllers"]

    run_cli("report", artifact_path, "--eval", EVAL, "-o", tmp_path / "c", "--no-figures",
            "--compare-strategy", "scan")
    runs = json.loads((tmp_path / "c" / "report.json").read_text())["runs"]
    r = epc.report(str(artifact_path), str(EVAL), compare_strategy="scan")
    assert r["growth"] is None and r["comparison"]["strategy"] == "scan"
    for mine, theirs in [(r, runs[0]), (r["comparison"], runs[1])]:
        assert mine["label"] == theirs["label"]
        assert mine["summary"]["hits"] == theirs["summary"]["hits"]
        assert mine["markov"] == theirs["markov"]
    with pytest.raises(ValueError, match="need --grow"):
        epc.report(str(artifact_path), str(EVAL), anticipate=3)
