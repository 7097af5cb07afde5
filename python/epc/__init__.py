"""epc: Experience-driven Predictive Control databases from Python.

    import epc
    art = epc.load("outer.h5")                 # epc::io::read_artifact + Database::create
    db = art[0]                                # or art["outer_loop"]
    db.info()                                  # what `epc inspect --json` shows
    ws = db.workspace()                        # epc::QueryWorkspace, one per thread
    res = ws.query(db.nominal_parameters())    # one tick: res.u, res.status, ...
    ref = epc.Reference.csv("datasets/trajectories/synthetic_flight_100hz.csv")
    x = epc.ParameterFormer(db).form(state, ref, t)  # the tick's parameters, as flown
    batch = ws.query_batch(Theta)              # K ticks, dict of arrays
    flight = epc.simulate("datasets/configs/default.yaml", database=db)
    rep = epc.report("outer.h5", "datasets/evaluation/heldout.yaml")  # epc report's replay
    epc.validate("outer.h5")                   # `epc validate --json` as a dict
    epc.build("datasets/configs/ci_small.yaml", "db.h5")  # `epc build`, the same bytes

A parameter vector stacks the MPC parameters of one tick as [r, c, uref, gx, gu]
(Database.parameter_slices); docs/python.md describes every call.
"""
import numpy as _np

from ._core import (
    Artifact,
    Database,
    EpcError,
    ParameterFormer,
    QueryResult,
    QueryStatus,
    Reference,
    Table,
    Workspace,
    build,
    experiment,
    explore,
    load,
    merge,
    report,
    simulate,
    validate,
)

__all__ = [
    "Artifact",
    "Database",
    "EpcError",
    "ParameterFormer",
    "QueryResult",
    "QueryStatus",
    "Reference",
    "Table",
    "Workspace",
    "build",
    "experiment",
    "explore",
    "load",
    "merge",
    "report",
    "simulate",
    "validate",
    "stack_parameters",
    "witness_parameters",
]


def stack_parameters(db, r, c, uref, gx, gu):
    """The parameter vector [r, c, uref, gx, gu] of `db` (Database.parameter_size,) float64.

    r: N nx references relative to the current state, c: nx affine term, uref: N nu input
    references, gx: mx state-row bounds, gu: mu input-row bounds (each flattened in the MPC's
    stacking order). Raises ValueError when a field has the wrong length.
    """
    s = db.parameter_slices
    x = _np.empty(db.parameter_size)
    for name, value in (("r", r), ("c", c), ("uref", uref), ("gx", gx), ("gu", gu)):
        v = _np.asarray(value, dtype=_np.float64).ravel()
        n = s[name].stop - s[name].start
        if v.size != n:
            raise ValueError(f"{name}: expected {n} values, got {v.size}")
        x[s[name]] = v
    return x


def witness_parameters(table):
    """The parameter vectors of the ticks that created the entries of `table`.

    (entries, parameter_size) float64: each row [witness_theta, witness_bounds] of one entry,
    the parameters recorded by the exploration when it stored that controller. A new array.
    """
    return _np.hstack([table.witness_theta, table.witness_bounds])
