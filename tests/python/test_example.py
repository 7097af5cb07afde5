"""scripts/plot_database.py on the small test database: it flies the CSV log, writes a PNG of
the figure and reports the flight epc.simulate gives; a missing database is an error."""
import subprocess
import sys

import epc
from conftest import CONFIG, SOURCE

SCRIPT = SOURCE / "scripts" / "plot_database.py"
CSV = SOURCE / "datasets" / "trajectories" / "synthetic_flight_20hz.csv"


def test_plot_database_writes_the_figure(artifact_path, tmp_path):
    png = tmp_path / "db.png"
    r = subprocess.run([sys.executable, SCRIPT, "--database", artifact_path, "--config", CONFIG,
                        "--reference", CSV, "--out", png], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000
    flight = epc.simulate(str(CONFIG), database=str(artifact_path), reference=str(CSV))
    assert f"{len(flight['log']['t'])} ticks, {flight['hits']} from the database" in r.stdout


def test_plot_database_without_a_database(tmp_path):
    r = subprocess.run([sys.executable, SCRIPT, "--database", tmp_path / "none.h5",
                        "--out", tmp_path / "x.png"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "none.h5: no such file" in r.stderr
    assert not (tmp_path / "x.png").exists()
