"""The installed package: `cmake --install` puts epc beside the C++ package, and Debian's
interpreter imports it from there (not from the build tree) and queries a database."""
import os
import pathlib
import subprocess
import sys

import epc


def test_installed_module_imports_and_queries(artifact_path, tmp_path):
    prefix = tmp_path / "prefix"
    r = subprocess.run(["cmake", "--install", os.environ["EPC_BUILD_DIR"], "--prefix", prefix],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    site = prefix / "lib" / "python3" / "dist-packages"
    for f in ("__init__.py", "__init__.pyi", "_core.pyi", "py.typed"):
        assert (site / "epc" / f).is_file(), f
    assert list((site / "epc").glob("_core*.so"))
    # beside the C++ package
    assert list(prefix.glob("lib*/cmake/epc/epcConfig.cmake"))
    code = ("import epc, sys; db = epc.load(sys.argv[1])[0]; "
            "r = db.workspace().query(db.nominal_parameters()); "
            "print(epc.__file__); print(r.u.tobytes().hex())")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    r = subprocess.run([sys.executable, "-c", code, artifact_path], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    where, u = r.stdout.split()
    assert pathlib.Path(where).resolve().is_relative_to(site.resolve())
    db = epc.load(artifact_path)[0]
    assert u == db.workspace().query(db.nominal_parameters()).u.tobytes().hex()
