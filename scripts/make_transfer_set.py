#!/usr/bin/env python3
"""Writes the transfer evaluation set under datasets/evaluation/transfer/.

References of kinds the exploration never flies, made by generators of this script alone
(none of them is a family of compiler/src/trajectory_family.cpp), written the way flight
logs and planners deliver them: positions and yaw only, at 10, 20, 50 or 100 Hz, with
Gaussian measurement noise of 1 mm to 3 cm per position axis, yaw wrapped to (-pi, pi].
The compiler differentiates them through its CSV path, as it does a user's log.

  racing     closed loops of random Fourier harmonics at 5-9 m/s mean speed with tight
             turns (curvature radius down to ~2 m), yaw facing the velocity
  bangbang   time-optimal-like rest-to-rest moves: bang-bang acceleration (3-8 m/s^2) with
             a coast at a speed cap of 2-7 m/s, between random points in a 30 m box
  long       60-120 s patrols (racetrack, lawnmower, random legs) at 2.5-6 m/s: the
             reference stays above the 1.65 m/s bound for tens of seconds
  spiral     climbing and descending helices, radius 2-10 m, 1.5-6 m/s, climb 0.2-1.5 m/s
  hover      hover (with drift of a few cm) and setpoint jumps of 1-6 m taken by a
             second-order response (natural frequency 1-3 rad/s, damping 0.5-1)
  wander     a pilot's wander: velocity an Ornstein-Uhlenbeck process (0.5-3.5 m/s, time
             constant 1-6 s), integrated twice through a smooth filter

Deterministic: Python's own Mersenne Twister (random.Random) with fixed seeds (70001...),
specified and the same on every platform; standard library only. Rerun with
  /usr/bin/python3 scripts/make_transfer_set.py
to rebuild the files bit for bit. With --out, --seed and --scale it writes other sets of
the same kinds (the refinement's validation set of the default build:
  /usr/bin/python3 scripts/make_transfer_set.py --out datasets/evaluation/refinement \\
      --seed 80001
).
"""
import argparse
import math
import os
import random

RATES = (10, 20, 50, 100)
SEED0 = 70001
Z_MIN = 0.6


def wrap(a):
    return math.remainder(a, 2 * math.pi)


def face(vx, vy, last):
    """Heading of the horizontal velocity, or the last one where the vehicle hovers."""
    return math.atan2(vy, vx) if math.hypot(vx, vy) > 0.3 else last


def along(pts, s, q):
    """The point at arc length q of the polyline pts, whose cumulative lengths are s."""
    lo, hi = 0, len(s) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if s[mid] <= q:
            lo = mid
        else:
            hi = mid
    f = (q - s[lo]) / max(1e-12, s[hi] - s[lo])
    return (pts[lo][0] + f * (pts[hi][0] - pts[lo][0]),
            pts[lo][1] + f * (pts[hi][1] - pts[lo][1]))


class Path:
    """A reference: position (and yaw, None = face the velocity) as a function of time."""

    def __init__(self, kind, desc, duration, pos, yaw=None):
        self.kind, self.desc, self.duration, self.pos, self.yaw = kind, desc, duration, pos, yaw


def racing(rng):
    # A closed loop x(s), y(s) of 2-4 random harmonics, traversed at constant speed along
    # its arc length; a height wave on top.
    n = rng.randint(2, 4)
    harm = [(k, rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))
            for k in range(1, n + 1)]
    scale = rng.uniform(6, 14)
    zc, za = rng.uniform(1.5, 4), rng.uniform(0, 1.5)

    def shape(u):
        x = y = 0.0
        for k, a, b, c, d in harm:
            w = 1.0 / k
            x += w * (a * math.cos(k * u) + b * math.sin(k * u))
            y += w * (c * math.cos(k * u) + d * math.sin(k * u))
        return scale * x, scale * y

    # arc-length table
    m = 4000
    pts = [shape(2 * math.pi * i / m) for i in range(m + 1)]
    s = [0.0]
    for i in range(m):
        s.append(s[-1] + math.dist(pts[i], pts[i + 1]))
    length = s[-1]
    speed = rng.uniform(5, 9)
    laps = rng.uniform(1.5, 3.5)
    duration = min(90.0, max(20.0, laps * length / speed))
    ramp = 2.5  # s to reach speed from rest: a race starts from hover

    def arc(t):
        if t < ramp:
            return speed * t * t / (2 * ramp)
        return speed * (t - ramp / 2)

    def pos(t):
        q = arc(t) % length
        x, y = along(pts, s, q)
        z = zc + za * math.sin(2 * math.pi * q / length * 2)
        return x, y, max(Z_MIN, z)

    return Path("racing", f"{n} harmonics, loop {length:.0f} m at {speed:.1f} m/s",
                duration, pos)


def bangbang(rng):
    # Rest-to-rest legs, each time-optimal for a per-axis-free straight move: accelerate at
    # a_max, coast at v_max, brake at a_max (a triangle when the leg is short).
    a_max, v_max = rng.uniform(3, 8), rng.uniform(2, 7)
    legs, t, p = [], 0.0, (0.0, 0.0, rng.uniform(1, 3))
    for _ in range(rng.randint(4, 9)):
        q = (rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(Z_MIN + 0.4, 6))
        d = math.dist(p, q)
        ta = v_max / a_max
        if d < v_max * ta:  # triangle
            ta = math.sqrt(d / a_max)
            tc = 0.0
        else:
            tc = (d - v_max * ta) / v_max
        T = 2 * ta + tc
        legs.append((t, T, ta, tc, p, q, d))
        t += T + rng.uniform(0.0, 1.5)  # a short hover between legs
        p = q
    duration = t + 1.0

    def pos(tq):
        last = legs[0][4]
        for t0, T, ta, tc, p0, q0, d in legs:
            if tq < t0:
                return last
            if tq <= t0 + T:
                tau = tq - t0
                a = d / max(1e-9, ta * (ta + tc))  # the acceleration that covers d
                if tau < ta:
                    s = 0.5 * a * tau * tau
                elif tau < ta + tc:
                    s = 0.5 * a * ta * ta + a * ta * (tau - ta)
                else:
                    r = T - tau
                    s = d - 0.5 * a * r * r
                f = s / d if d > 0 else 1.0
                return tuple(p0[i] + f * (q0[i] - p0[i]) for i in range(3))
            last = q0
        return last

    yaw0 = rng.uniform(-math.pi, math.pi)
    return Path("bangbang", f"{len(legs)} legs, a_max {a_max:.1f} m/s^2, v_max {v_max:.1f} m/s",
                duration, pos, yaw=lambda t: yaw0)


def long_flight(rng):
    # A patrol of 60-120 s over 40-80 m: straight legs at cruise speed joined by turns of
    # radius 2-6 m (racetrack), or a lawnmower, or random legs.
    kind = rng.choice(["racetrack", "lawnmower", "legs"])
    speed = rng.uniform(2.5, 6)
    duration = rng.uniform(60, 120)
    z = rng.uniform(1, 5)
    pts = []
    if kind == "racetrack":
        L, W = rng.uniform(20, 60), rng.uniform(4, 12)
        pts = [(0, 0), (L, 0), (L, W), (0, W)] * 20
    elif kind == "lawnmower":
        L, W = rng.uniform(20, 50), rng.uniform(3, 8)
        for k in range(40):
            pts += [(0, k * W), (L, k * W)] if k % 2 == 0 else [(L, k * W), (0, k * W)]
    else:
        pts = [(rng.uniform(-40, 40), rng.uniform(-40, 40)) for _ in range(60)]
    # corner-cut polyline: a circular blend of radius r at each corner via a Chaikin-like
    # smoothing (three passes), then constant speed along the arc length
    for _ in range(3):
        new = [pts[0]]
        for a, b in zip(pts, pts[1:]):
            new += [(0.75 * a[0] + 0.25 * b[0], 0.75 * a[1] + 0.25 * b[1]),
                    (0.25 * a[0] + 0.75 * b[0], 0.25 * a[1] + 0.75 * b[1])]
        pts = new
    s = [0.0]
    for i in range(len(pts) - 1):
        s.append(s[-1] + math.dist(pts[i], pts[i + 1]))
    ramp = 2.0
    zamp = rng.uniform(0, 1)

    def pos(t):
        q = speed * t * t / (2 * ramp) if t < ramp else speed * (t - ramp / 2)
        q = min(q, s[-1])
        x, y = along(pts, s, q)
        return x, y, z + zamp * math.sin(0.1 * t)

    return Path("long", f"{kind} at {speed:.1f} m/s", duration, pos)


def spiral(rng):
    radius, speed = rng.uniform(2, 10), rng.uniform(1.5, 6)
    climb = rng.uniform(0.2, 1.5) * rng.choice([-1, 1])
    duration = rng.uniform(30, 90)
    z0 = 1.0 if climb > 0 else 1.0 + abs(climb) * duration
    w = speed / radius
    ramp = 3.0
    sign = rng.choice([-1, 1])

    def angle(t):
        return w * t * t / (2 * ramp) if t < ramp else w * (t - ramp / 2)

    def pos(t):
        a = sign * angle(t)
        return radius * math.cos(a), radius * math.sin(a), z0 + climb * t

    return Path("spiral", f"radius {radius:.1f} m, {speed:.1f} m/s, climb {climb:+.2f} m/s",
                duration, pos)


def hover(rng):
    # Setpoints held 2-8 s; the reference is a damped second-order response to each jump
    # (as an onboard position filter would make from a stick or a waypoint command).
    wn, zeta = rng.uniform(1, 3), rng.uniform(0.5, 1.0)
    sp, t, p = [], 0.0, (0.0, 0.0, rng.uniform(1, 3))
    while t < rng.uniform(30, 60):
        sp.append((t, p))
        t += rng.uniform(2, 8)
        jump = rng.uniform(1, 6)
        ang = rng.uniform(-math.pi, math.pi)
        p = (p[0] + jump * math.cos(ang), p[1] + jump * math.sin(ang),
             min(6.0, max(Z_MIN + 0.4, p[2] + rng.uniform(-1.5, 1.5))))
    duration = t
    dt = 0.001
    # integrate the filter on a fine grid once (exactly reproducible: fixed step, fixed order)
    n = int(duration / dt) + 2
    x, v, traj, j = list(sp[0][1]), [0.0, 0.0, 0.0], [], 0
    drift = [rng.uniform(0, 2 * math.pi) for _ in range(3)]
    for k in range(n):
        tk = k * dt
        while j + 1 < len(sp) and sp[j + 1][0] <= tk:
            j += 1
        target = sp[j][1]
        for i in range(3):
            acc = wn * wn * (target[i] - x[i]) - 2 * zeta * wn * v[i]
            v[i] += acc * dt
            x[i] += v[i] * dt
        traj.append(tuple(x[i] + 0.03 * math.sin(0.7 * tk + drift[i]) for i in range(3)))

    def pos(t):
        return traj[min(len(traj) - 1, int(round(t / dt)))]

    yaw0 = rng.uniform(-math.pi, math.pi)
    return Path("hover", f"{len(sp)} setpoints, wn {wn:.2f} rad/s, zeta {zeta:.2f}", duration,
                pos, yaw=lambda t: yaw0 + 0.3 * math.sin(0.2 * t))


def wander(rng):
    sigma, tau = rng.uniform(0.5, 3.5), rng.uniform(1, 6)
    duration = rng.uniform(40, 100)
    dt = 0.001
    n = int(duration / dt) + 2
    v, a, x = [0.0] * 3, [0.0] * 3, [0.0, 0.0, rng.uniform(2, 4)]
    vc = [0.0] * 3  # OU velocity command
    traj = []
    k_filter = 3.0  # rad/s: the vehicle-like smoothing of the commanded velocity
    for k in range(n):
        for i in range(3):
            s = sigma * (0.3 if i == 2 else 1.0)
            vc[i] += -vc[i] / tau * dt + s * math.sqrt(2 * dt / tau) * rng.gauss(0, 1)
            # critically damped second-order tracking of the command: smooth acceleration
            a[i] += (k_filter * k_filter * (vc[i] - v[i]) - 2 * k_filter * a[i]) * dt
            v[i] += a[i] * dt
            x[i] += v[i] * dt
        if x[2] < Z_MIN + 0.4:  # the pilot keeps off the ground
            vc[2] = abs(vc[2])
        traj.append(tuple(x))

    def pos(t):
        return traj[min(len(traj) - 1, int(round(t / dt)))]

    return Path("wander", f"OU velocity sigma {sigma:.1f} m/s, tau {tau:.1f} s", duration, pos)


# (generator, count): 32 references in all
PLAN = [(racing, 6), (bangbang, 6), (long_flight, 6), (spiral, 5), (hover, 4), (wander, 5)]


def write(path, ref, rate, sigma, sigma_yaw, rng):
    rows = int(math.floor(ref.duration * rate)) + 1
    last_yaw = 0.0
    eps = 1e-3
    with open(path, "w", newline="\n") as f:
        f.write(f"# SYNTHETIC reference ({ref.kind}: {ref.desc}), {ref.duration:.1f} s,\n")
        f.write(f"# positions and yaw only, {rate} Hz, Gaussian noise {sigma * 1000:.1f} mm /"
                f" {sigma_yaw:.3f} rad.\n# Made by scripts/make_transfer_set.py.\n")
        f.write("t,px,py,pz,yaw\n")
        for k in range(rows):
            t = k / rate
            x, y, z = ref.pos(t)
            if ref.yaw is None:
                xa, ya, _ = ref.pos(max(0.0, t - eps))
                xb, yb, _ = ref.pos(t + eps)
                last_yaw = face((xb - xa), (yb - ya), last_yaw) if t > 0 else face(
                    xb - xa, yb - ya, 0.0)
                yaw = last_yaw
            else:
                yaw = ref.yaw(t)
            x += rng.gauss(0, sigma)
            y += rng.gauss(0, sigma)
            z += rng.gauss(0, sigma)
            yaw = wrap(yaw + rng.gauss(0, sigma_yaw))
            f.write(f"{t:.3f},{x:.5f},{y:.5f},{z:.5f},{yaw:.5f}\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=os.path.join("datasets", "evaluation", "transfer"),
                        help="folder for the CSV files (relative to the repository root)")
    parser.add_argument("--seed", type=int, default=SEED0, help="seed of the first reference")
    parser.add_argument("--scale", type=int, default=1,
                        help="references per kind: this many times the plan's count")
    args = parser.parse_args()
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    out = os.path.join(root, args.out)
    os.makedirs(out, exist_ok=True)
    names = []
    seed = args.seed
    for gen, count in PLAN:
        for i in range(count * args.scale):
            rng = random.Random(seed)
            ref = gen(rng)
            # 100 Hz only for the shorter references, to keep the files small
            rate = rng.choice(RATES if ref.duration <= 60 else RATES[:3])
            sigma = math.exp(rng.uniform(math.log(0.001), math.log(0.03)))
            sigma_yaw = rng.uniform(0.002, 0.03)
            name = f"{ref.kind}_{i}_{rate}hz.csv"
            write(os.path.join(out, name), ref, rate, sigma, sigma_yaw, rng)
            names.append(name)
            seed += 1
    return names


if __name__ == "__main__":
    for n in main():
        print(n)
