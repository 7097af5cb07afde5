"""Forged artifacts: values changed, then every digest, the problem hash and the header
recomputed (adversary.forge), so that only the semantic checks can catch them.

For each forgery `epc validate` must exit 1 naming the dataset; the ones the loader is meant
to catch (the runtime would misbehave on them) must also make `epc inspect` exit 2 naming the
dataset. Nothing may crash. One small artifact is built once and forged many times.
"""
import os

import numpy as np

import adversary
from adversary import Suite, first_database, forge, replace

s = Suite()
work = s.scratch("base")

# A tiny build: the default vehicle and outer-loop problem, three short flights, so that
# `epc validate` (Ipopt at every witness) stays quick under the sanitizers as well.
exploration = os.path.join(work, "tiny_exploration.yaml")
with open(exploration, "w", encoding="utf-8") as f:
    f.write("""simulator: {plant: double_integrator, outer_rate: 100}
flight: {settle_time: 0.2}
max_controllers_per_table: 12
trajectories:
  - {family: circle, count: 2, seed: 1, radius: [0.5, 3.0], speed: [1.0, 3.0],
     height: [0.5, 2.0], duration: 3}
  - {family: step, count: 2, seed: 3, steps: [2, 3], box: {x: [-3, 3], y: [-3, 3], z: [0.5, 2]},
     hold: [0.5, 1.0], duration: 3}
""")
config = os.path.join(work, "tiny.yaml")
with open(config, "w", encoding="utf-8") as f:
    f.write(f"""vehicle: {s.path('datasets', 'vehicles', 'hexarotor.yaml')}
problem: {s.path('datasets', 'problems', 'outer_loop.yaml')}
exploration: {exploration}
""")
base = os.path.join(work, "base.h5")
# A short database name keeps the dataset paths in the messages short.
built = s.run(["build", config, "-o", base, "--no-evaluation", "-q", "--name", "db"],
              timeout=300)
if not s.expect("a small artifact builds", built, 0):
    s.finish()
s.expect("the unforged artifact validates", s.run(["validate", base, "--samples", "20"]), 0)


def problem(f):
    return first_database(f)["problem"]


def setter(group, name, fn):
    """mutate: dataset `name` of the group `group(f)` replaced by fn(its values)."""
    def mutate(f):
        g = group(f)
        replace(g, name, fn(np.array(g[name][()])))
    return mutate


def limits(fn):
    def mutate(f):
        db = first_database(f)
        replace(db, "parameter_limits", fn(db["parameter_limits"][()]))
    return mutate


def table(t):
    return lambda f: first_database(f)["tables"][str(t)]


def vehicle(f):
    return first_database(f)["vehicle"]


def fallback(f):
    return first_database(f)["fallback"]


def first_input_row(f):
    """Index of the first input row in the stacked row metadata (state rows come first)."""
    return int(np.sum(problem(f)["state_row_counts"][()]))


def flip_sign_of_first_input_row(f):
    i = first_input_row(f)
    replace(problem(f), "row_box_sign", np.array(problem(f)["row_box_sign"][()]) * np.where(
        np.arange(problem(f)["row_box_sign"].shape[0]) == i, -1, 1))


def move_index_of_first_input_row(f):
    i = first_input_row(f)
    v = np.array(problem(f)["row_box_index"][()])
    v[i] = (v[i] + 1) % 3
    replace(problem(f), "row_box_index", v)


def box_state_row_marked_general(f):
    # A box row marked general but its sign kept: the metadata contradicts itself.
    v = np.array(problem(f)["row_box_index"][()])
    v[0] = -1
    replace(problem(f), "row_box_index", v)


def huge_dt_zero_dynamics(f):
    p = problem(f)
    replace(p, "dt", np.float64(1e20))
    replace(p, "A", np.zeros(p["A"].shape))
    replace(p, "B", np.zeros(p["B"].shape))


def first_matrix(fn):
    """mutate: the cached M_a of the first non-empty entry of table 0 replaced by fn(M)."""
    def mutate(f):
        t = first_database(f)["tables"]["0"]
        off = t["active_offsets"][()]
        moff = t["matrix_offsets"][()]
        m = np.array(t["matrices"][()])
        for e in range(len(off) - 1):
            na = int(off[e + 1] - off[e])
            if na >= 2:
                a = int(moff[e])
                m[a:a + na * na] = fn(m[a:a + na * na].reshape(na, na)).reshape(-1)
                break
        replace(t, "matrices", m)
    return mutate


def indefinite(M):
    w, V = np.linalg.eigh(M)
    w[0] = -w[0]
    return V @ np.diag(w) @ V.T


def inertia_not_rigid(I):
    return np.diag([0.01, 0.01, 1.0])


def out_of_range(v):
    v = np.array(v)
    v[0] = 1 << 20
    return v


def not_an_involution(v):
    v = np.array(v)
    v[0], v[1] = v[1], v[0]
    if v[v[0]] == 0:  # still an involution: break it for sure
        v[0] = (v[0] + 1) % len(v)
    return v


# (name, mutate, datasets validate and the loader must name, whether the loader refuses)
LOADER, VALIDATE_ONLY = True, False
cases = [
    # 4: infeasible nominal bounds
    ("gu negated", setter(problem, "gu", lambda v: -v), ["problem/gu"], LOADER),
    ("gx := -gx - 1", setter(problem, "gx", lambda v: -v - 1), ["problem/gx"], LOADER),
    # 5: row metadata against the rows
    ("row_box_sign of an input row flipped", flip_sign_of_first_input_row,
     ["problem/row_box_sign"], LOADER),
    ("row_box_index of an input row moved", move_index_of_first_input_row,
     ["problem/row_box_index"], LOADER),
    ("a box row marked general", box_state_row_marked_general, ["problem/row_box_sign"], LOADER),
    # 6: the discretization
    ("dt 1e20 with A = 0 and B = 0", huge_dt_zero_dynamics, ["problem/dt"], LOADER),
    ("B = 0", setter(problem, "B", lambda v: 0 * v), ["problem/B"], LOADER),
    ("A = 0", setter(problem, "A", lambda v: 0 * v), ["problem/A"], LOADER),
    ("dt doubled, A and B kept", setter(problem, "dt", lambda v: 2 * v), ["problem/A"],
     VALIDATE_ONLY),
    ("B scaled by 1.5", setter(problem, "B", lambda v: 1.5 * v), ["problem/B"], VALIDATE_ONLY),
    # 20: cached M_a
    ("M_a negated", first_matrix(lambda M: -M), ["tables/0/matrices"], LOADER),
    ("M_a indefinite", first_matrix(indefinite), ["tables/0/matrices"], LOADER),
    ("M_a zero", first_matrix(lambda M: 0 * M), ["tables/0/matrices"], LOADER),
    # weights, fallback, vehicle
    ("Q not PSD", setter(problem, "Q", lambda v: -v), ["problem/Q"], LOADER),
    ("R zero", setter(problem, "R", lambda v: 0 * v), ["problem/R"], LOADER),
    ("fallback horizon 0", setter(fallback, "horizon", lambda v: 0 * v), ["fallback/horizon"],
     LOADER),
    ("fallback iterations 2^31-1",
     setter(fallback, "max_iterations", lambda v: np.int32(2**31 - 1)),
     ["fallback/max_iterations"], LOADER),
    ("fallback slack 1e300", setter(fallback, "slack_weight", lambda v: np.float64(1e300)),
     ["fallback/slack_weight"], LOADER),
    ("vehicle mass 0", setter(vehicle, "mass", lambda v: 0 * v), ["vehicle/mass"], LOADER),
    ("vehicle mass 1e300", setter(vehicle, "mass", lambda v: np.float64(1e300)),
     ["vehicle/mass"], VALIDATE_ONLY),
    ("gravity negative", setter(vehicle, "gravity", lambda v: -v), ["vehicle/gravity"], LOADER),
    ("gravity 1e6", setter(vehicle, "gravity", lambda v: np.float64(1e6)), ["vehicle/gravity"],
     VALIDATE_ONLY),
    ("inertia indefinite", setter(vehicle, "inertia", lambda v: -v), ["vehicle/inertia"], LOADER),
    ("inertia of no rigid body", setter(vehicle, "inertia", inertia_not_rigid),
     ["vehicle/inertia"], VALIDATE_ONLY),
    # ids and orders
    ("cold order out of range", setter(table(0), "cold_order", out_of_range),
     ["tables/0/cold_order"], LOADER),
    ("Omega id out of range", setter(table(0), "omega", out_of_range), ["tables/0/omega"], LOADER),
    ("mirror not an involution", setter(table(0), "mirror", not_an_involution),
     ["tables/0/mirror"], LOADER),
    # the query's magnitude limits (parameter_limits: r, c, uref, gx, gu)
    ("parameter limits zero", limits(lambda v: 0 * v), ["parameter_limits"], LOADER),
    ("parameter limit NaN", limits(lambda v: np.where(np.arange(5) == 2, np.nan, v)),
     ["parameter_limits"], LOADER),
    ("parameter limits +inf", limits(lambda v: v * np.inf), ["parameter_limits"], LOADER),
    ("parameter limits 1e300 (protection off)", limits(lambda v: 0 * v + 1e300),
     ["parameter_limits"], VALIDATE_ONLY),
    ("parameter limits below the witnesses", limits(lambda v: 0 * v + 1e-3),
     ["parameter_limits", "witness"], VALIDATE_ONLY),
    # sizes that would make a careless loader allocate gigabytes
    ("N = 2^30", setter(problem, "N", lambda v: np.int32(2**30)), ["problem/"], LOADER),
    ("nx = 2^30", setter(problem, "nx", lambda v: np.int32(2**30)), ["problem/"], LOADER),
]



def forge_any(src, dst, mutate):
    """forge(), also for sizes the independent reader cannot hash (N beyond the stored Q):
    such a problem keeps a placeholder hash, and the loader must stop at the size first."""
    exact = adversary.ia.problem_hash

    def tolerant(db):
        try:
            return exact(db)
        except (IndexError, ValueError):
            return "0" * 16
    adversary.ia.problem_hash = tolerant
    try:
        return forge(src, dst, mutate)
    finally:
        adversary.ia.problem_hash = exact


for name, mutate, names, loader in cases:
    d = s.scratch("case")
    art = forge_any(base, os.path.join(d, "forged.h5"), mutate)
    v = s.run(["validate", art, "--samples", "20", "--json"])
    s.expect(f"{name}: validate exits 1", v, 1, names=names)
    i = s.run(["inspect", art])
    if loader:
        s.expect(f"{name}: the loader refuses it", i, 2, names=names)
    else:
        s.expect(f"{name}: the loader accepts it (validate's to judge)", i, 0)

# 20: a config that builds an inner database the artifact lacks.
rigid = os.path.join(work, "rigid_exploration.yaml")  # the inner loop flies the rigid body
with open(exploration, encoding="utf-8") as f, open(rigid, "w", encoding="utf-8") as g:
    g.write(f.read().replace("double_integrator", "rigid_body"))
cascaded = os.path.join(work, "cascaded.yaml")
with open(cascaded, "w", encoding="utf-8") as f:
    f.write(f"""vehicle: {s.path('datasets', 'vehicles', 'hexarotor.yaml')}
problem: {s.path('datasets', 'problems', 'outer_loop.yaml')}
inner_problem: {s.path('datasets', 'problems', 'inner_loop.yaml')}
exploration: {rigid}
""")
s.expect("validate --config with an inner_problem refuses an artifact without the inner database",
         s.run(["validate", base, "--config", cascaded, "--samples", "20", "--json"]), 1,
         names=["inner_loop", "missing database"])
s.expect("validate --config without an inner_problem accepts it",
         s.run(["validate", base, "--config", config, "--samples", "20"]), 0)
s.finish()
