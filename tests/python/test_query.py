"""epc.load, Database.info, the table arrays and the query against independent truths: the
epc CLI's inspect output, h5py's reading of the artifact and the C++ runtime alone
(query_truth), bitwise."""
import json

import h5py
import numpy as np
import pytest

import epc
from conftest import cpp_queries, recorded_ticks, run_cli

FIELDS = ["mirror", "active_offsets", "active_rows", "matrix_offsets", "matrices",
          "witness_block", "witness_mirrored", "visits", "importance", "phi_from", "phi_to",
          "phi_count", "omega_offsets", "omega", "cold_order"]


def test_info_equals_epc_inspect(artifact_path):
    art = epc.load(str(artifact_path))
    expected = json.loads(run_cli("inspect", str(artifact_path), "--json").stdout)
    assert art.info() == expected
    assert [db.info() for db in art.databases] == expected["databases"]
    assert art.schema_version == expected["schema_version"]
    assert len(art) == len(expected["databases"]) == 1
    assert art[0].name == art["outer_loop"].name == "outer_loop"
    with pytest.raises(KeyError, match="no database named 'nope'"):
        art["nope"]
    with pytest.raises(IndexError):
        art[1]


def test_arrays_equal_the_file_and_are_views(artifact_path):
    art = epc.load(artifact_path)
    db = art[0]
    with h5py.File(artifact_path, "r") as f:
        g = f["databases"][db.name]
        assert len(db.tables) == len(g["tables"])
        for t in db.tables:
            h = g["tables"][str(t.index)]
            assert t.table_rows == h["table_rows"][()]
            # The recorded budget, or where the artifact records none (0), the derived one.
            stored = h["candidate_budget"][()]
            assert t.candidate_budget == stored if stored > 0 else t.candidate_budget >= 1
            for name in FIELDS:
                a = getattr(t, name)
                stored = h[name][()]
                assert a.dtype == stored.dtype, name
                np.testing.assert_array_equal(a, stored, err_msg=name)
                # A view of the loaded database: no copy, read-only, the same memory each time.
                assert not a.flags.writeable and not a.flags.owndata, name
                if a.size:
                    assert np.shares_memory(a, getattr(t, name)), name
            wt = h["witness_theta"][()].reshape(t.entries, db.theta_size)
            np.testing.assert_array_equal(t.witness_theta, wt)
            wb = h["witness_bounds"][()].reshape(t.entries, db.bound_size)
            np.testing.assert_array_equal(t.witness_bounds, wb)
            with pytest.raises(ValueError):
                t.matrices[0] = 1.0
        # The nominal parameters: zero r, c, uref and the problem's stacked bounds.
        x = db.nominal_parameters()
        s = db.parameter_slices
        np.testing.assert_array_equal(x[s["gx"]], g["problem"]["gx"][()])
        np.testing.assert_array_equal(x[s["gu"]], g["problem"]["gu"][()])
        assert not x[: db.theta_size].any()
        assert db.parameter_size == db.theta_size + db.bound_size == s["gu"].stop


def test_controllers_active_sets_and_matrices(artifact_path):
    db = epc.load(artifact_path)[0]
    t = db.tables[0]
    assert t.symmetric and t.oriented == 2 * t.entries
    off, moff = t.active_offsets, t.matrix_offsets
    for e in range(t.entries):
        rows = t.active_rows[off[e]:off[e + 1]]
        np.testing.assert_array_equal(t.active_set(2 * e), rows)
        np.testing.assert_array_equal(t.active_set(2 * e + 1), t.mirror[rows])
        na = len(rows)
        M = t.M(e)
        assert M.shape == (na, na)
        np.testing.assert_array_equal(M, t.matrices[moff[e]:moff[e] + na * na].reshape(na, na).T)
        if na:
            assert np.shares_memory(M, t.matrices)
    with pytest.raises(IndexError, match="oriented controller"):
        t.active_set(t.oriented)
    # The dense transition matrix holds exactly the stored (from, to, count) triples.
    P = t.transition_matrix()
    assert P.sum() == t.phi_count.sum()
    np.testing.assert_array_equal(P[t.phi_from, t.phi_to], t.phi_count)
    # Omega(o) lists o's successors by decreasing count.
    for o in range(t.oriented):
        succ = t.omega[t.omega_offsets[o]:t.omega_offsets[o + 1]]
        assert np.all(np.diff(P[o, succ]) <= 0)
        assert set(succ) == set(np.nonzero(P[o])[0])


def test_query_bitwise_equals_cpp_runtime(artifact_path, tmp_path):
    db = epc.load(artifact_path)[0]
    X = recorded_ticks(db, copies=3, noise=0.3)
    truth = cpp_queries(artifact_path, X, tmp_path)
    # Both outcomes are exercised: stored controllers and solves.
    assert (truth["status"] == int(epc.QueryStatus.DATABASE)).sum() > len(X) // 4
    assert (truth["status"] == int(epc.QueryStatus.FALLBACK)).sum() > 0
    ws = db.workspace()
    u = np.empty_like(truth["u"])
    for k, x in enumerate(X):
        r = ws.query(x)
        u[k] = r.u
        assert int(r.status) == truth["status"][k], k
        assert r.candidates_checked == truth["candidates_checked"][k], k
        assert r.blocks_hit == truth["blocks_hit"][k], k
        np.testing.assert_array_equal(r.controllers, truth["controllers"][k])
        np.testing.assert_array_equal(ws.controllers, truth["controllers"][k])
    assert u.tobytes() == truth["u"].tobytes()
    b = db.workspace().query_batch(X)
    for key in ("u", "status", "candidates_checked", "blocks_hit", "controllers"):
        assert b[key].tobytes() == np.ascontiguousarray(truth[key]).tobytes(), key


def test_batch_of_100000_equals_the_per_call_loop(artifact_path, tmp_path):
    db = epc.load(artifact_path)[0]
    base = recorded_ticks(db, copies=1, noise=0.05, seed=1)
    reps = -(-100_000 // len(base))
    X = np.ascontiguousarray(np.tile(base, (reps, 1))[:100_000])
    assert X.shape == (100_000, db.parameter_size)
    batch = db.workspace().query_batch(X)
    ws = db.workspace()
    out = np.empty(db.nu)
    u = np.empty((len(X), db.nu))
    status = np.empty(len(X), dtype=np.int32)
    for k in range(len(X)):
        r = ws.query(X[k], out)
        u[k] = out
        status[k] = int(r.status)
    assert batch["u"].tobytes() == u.tobytes()
    np.testing.assert_array_equal(batch["status"], status)
    truth = cpp_queries(artifact_path, X, tmp_path)
    assert batch["u"].tobytes() == truth["u"].tobytes()
    np.testing.assert_array_equal(batch["candidates_checked"], truth["candidates_checked"])
    np.testing.assert_array_equal(batch["controllers"], truth["controllers"])


def test_out_argument_inputs_and_rejected_parameters(artifact_path):
    db = epc.load(artifact_path)[0]
    ws = db.workspace()
    x = db.nominal_parameters()
    out = np.full(db.nu, np.nan)
    r = ws.query(x, out)
    assert np.shares_memory(r.u, out) and np.isfinite(out).all()
    # A list or float32 input is converted; the command is the same.
    np.testing.assert_array_equal(db.workspace().query(list(x)).u, out)
    with pytest.raises(ValueError, match="float64"):
        ws.query(x, np.zeros(db.nu, dtype=np.float32))
    with pytest.raises(ValueError, match=f"{db.parameter_size} values"):
        ws.query(x[:-1])
    with pytest.raises(ValueError, match="2-D array"):
        ws.query_batch(x)
    bad = x.copy()
    bad[db.parameter_slices["c"].start] = np.nan
    r = ws.query(bad)
    assert r.status == epc.QueryStatus.REJECTED_INPUT
    assert r.rejected_field.startswith("c:")
    assert np.isfinite(r.u).all()
    s = db.parameter_slices
    np.testing.assert_array_equal(
        epc.stack_parameters(db, x[s["r"]], x[s["c"]], x[s["uref"]], x[s["gx"]], x[s["gu"]]), x)
    with pytest.raises(ValueError, match="uref: expected"):
        epc.stack_parameters(db, x[s["r"]], x[s["c"]], [], x[s["gx"]], x[s["gu"]])
    with pytest.raises(ValueError, match="order: expected"):
        db.workspace(order="nope")
    with pytest.raises(ValueError, match="eform_cache=True"):
        db.workspace(form="eform")
    # The other strategies answer the same commands on stored controllers' ticks.
    X = recorded_ticks(db, copies=0, noise=0.0)
    a = db.workspace().query_batch(X)
    e = epc.load(artifact_path, eform_cache=True)[0].workspace(form="eform").query_batch(X)
    s2 = db.workspace(order="scan").query_batch(X)
    s3 = db.workspace(order="last_use").query_batch(X)
    hit = (a["status"] == 0) & (e["status"] == 0) & (s2["status"] == 0) & (s3["status"] == 0)
    assert hit.mean() > 0.9
    np.testing.assert_allclose(e["u"][hit], a["u"][hit], rtol=0, atol=1e-9)
    np.testing.assert_allclose(s2["u"][hit], a["u"][hit], rtol=0, atol=1e-9)
    np.testing.assert_allclose(s3["u"][hit], a["u"][hit], rtol=0, atol=1e-9)
