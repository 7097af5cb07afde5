"""epc.Reference and epc.ParameterFormer: the parameters of a tick formed from a state and a
reference against the outer-loop parameterization computed here from the artifact's model
(eq. 2.25-2.27: references relative to the current state, input references from the reference
acceleration, c~ = A x - x), queried like any other tick; flights along a Reference equal the
CLI's trajectories."""
import h5py
import numpy as np
import pytest

import epc
from conftest import CONFIG, cpp_queries


def test_outer_loop_parameters_from_the_model(artifact_path, tmp_path):
    db = epc.load(artifact_path)[0]
    with h5py.File(artifact_path, "r") as f:
        g = f["databases"][db.name]["problem"]
        A, dt = g["A"][()], g["dt"][()]
        gx, gu = g["gx"][()], g["gu"][()]
    assert db.statistics["controller.feedforward_input"] == 1.0
    former = epc.ParameterFormer(db)
    assert former.state_size == 6
    ref = epc.Reference.csv(CONFIG.parent.parent / "trajectories" / "synthetic_flight_100hz.csv")
    rng = np.random.default_rng(3)
    s = db.parameter_slices
    rows = []
    for t in (0.0, 1.3, 7.25, ref.duration - 0.5):
        x = np.concatenate([ref.sample(t)["position"][0] + rng.normal(0, 0.2, 3),
                            rng.normal(0, 0.5, 3)])
        p = former.form(x, ref, t)
        rows.append(p)
        ahead = ref.sample(t + dt * np.arange(1, db.N + 1))
        r = np.hstack([ahead["position"] - x[:3], ahead["velocity"] - x[3:]]).ravel()
        np.testing.assert_allclose(p[s["r"]], r, rtol=0, atol=1e-12)
        uref = ref.sample(t + dt * np.arange(db.N))["acceleration"].ravel()
        np.testing.assert_allclose(p[s["uref"]], uref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p[s["c"]], A @ x - x, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(p[s["gu"]], gu)
    # At the origin at rest the state rows keep their nominal bounds.
    p0 = former.form(np.zeros(6), ref, 2.0)
    np.testing.assert_array_equal(p0[s["gx"]], gx)
    X = np.vstack(rows + [p0])
    truth = cpp_queries(artifact_path, X, tmp_path)
    assert db.workspace().query_batch(X)["u"].tobytes() == truth["u"].tobytes()
    with pytest.raises(ValueError, match="6 values"):
        former.form(np.zeros(5), ref, 0.0)


def test_reference_objects_fly_as_the_cli_trajectories(artifact_path):
    db = epc.load(artifact_path)[0]
    for ref, kwargs in ((epc.Reference.circle(radius=2.5, speed=3.0, duration=4.0),
                         {"radius": 2.5, "speed": 3.0, "duration": 4.0}),
                        (epc.Reference.line(length=5.0, segment_time=1.1, duration=4.0),
                         {"trajectory": "line", "length": 5.0, "segment_time": 1.1,
                          "duration": 4.0})):
        a = epc.simulate(str(CONFIG), database=db, reference=ref)
        b = epc.simulate(str(CONFIG), database=db, **kwargs)
        for key in ("queries", "hits", "fallbacks", "mean_candidates", "tracking_rms"):
            assert a[key] == b[key], key
        for key in ("position", "command", "status", "controllers"):
            np.testing.assert_array_equal(a["log"][key], b["log"][key])
        t = np.linspace(0, ref.duration, 7)
        smp = ref.sample(t)
        assert smp["position"].shape == (7, 3) and smp["yaw"].shape == (7,)
        np.testing.assert_array_equal(ref.sample(t[3])["position"][0], smp["position"][3])


def test_reference_errors(tmp_path):
    csv = tmp_path / "log.csv"
    csv.write_text("t,px,py\n0,0,0\n")
    with pytest.raises(epc.EpcError, match=r"log\.csv"):
        epc.Reference.csv(csv)
    with pytest.raises(ValueError, match="radius"):
        epc.Reference.circle(radius=-1)


def test_reference_from_arrays_flies_as_its_csv_file(artifact_path):
    csv = CONFIG.parent.parent / "trajectories" / "synthetic_flight_20hz.csv"
    data = np.loadtxt(csv, delimiter=",", comments="#", skiprows=4)
    t, p, yaw = data[:, 0], data[:, 1:4], data[:, 4]
    from_file = epc.Reference.csv(csv)
    from_arrays = epc.Reference.samples(t, p, yaw=yaw, name="log")
    assert from_arrays.name == "log" and from_arrays.duration == from_file.duration
    ts = np.linspace(-1.0, from_file.duration + 1.0, 333)
    for key, value in from_file.sample(ts).items():
        np.testing.assert_array_equal(from_arrays.sample(ts)[key], value, err_msg=key)
    db = epc.load(artifact_path)[0]
    a = epc.simulate(str(CONFIG), database=db, reference=from_arrays)
    b = epc.simulate(str(CONFIG), database=db, reference=str(csv))
    for key in ("position", "command", "status", "controllers"):
        np.testing.assert_array_equal(a["log"][key], b["log"][key])
    # Without yaw: yaw 0 throughout.
    flat = epc.Reference.samples(t, p)
    assert not flat.sample(ts)["yaw"].any()
    with pytest.raises(ValueError, match=r"position \(n, 3\)"):
        epc.Reference.samples(t, p[:, :2])
    with pytest.raises(epc.EpcError, match="mine"):
        epc.Reference.samples(t[::-1], p, name="mine")
