#!/usr/bin/env python3
"""Writes the synthetic 'recorded flight' examples under datasets/trajectories/.

They stand in for flight logs (motion capture or onboard estimates): positions and yaw only,
with measurement noise, at 20 Hz and 100 Hz. They are synthetic, made here from a known
path, so tests can compare what the CSV import derives with the truth:

  path    figure eight of Gerono, half-length 2 m, period 8 s, around (0.5, -0.3), with a
          slow height oscillation 1.2 +- 0.3 m (period 16 s); yaw faces the horizontal
          velocity, logged wrapped to (-pi, pi] as loggers do
  noise   Gaussian, sigma 3 mm per position axis and 0.01 rad on yaw
  length  20 s

Deterministic: a fixed seed of Python's own Mersenne Twister (random.Random), which is
specified and the same on every platform. Standard library only. Rerun with
  /usr/bin/python3 scripts/make_example_flights.py
to rebuild the files bit for bit.
"""
import math
import os
import random

HALF_LENGTH = 2.0
PERIOD = 8.0
CENTER = (0.5, -0.3)
HEIGHT, HEIGHT_AMPLITUDE, HEIGHT_PERIOD = 1.2, 0.3, 16.0
SIGMA_POSITION, SIGMA_YAW = 0.003, 0.01
LENGTH = 20.0


def truth(t):
    """Position and (unwrapped) yaw of the path at time t."""
    w = 2 * math.pi / PERIOD
    a, b = HALF_LENGTH, HALF_LENGTH / 2
    x = CENTER[0] + a * math.sin(w * t)
    y = CENTER[1] + b * math.sin(2 * w * t)
    z = HEIGHT + HEIGHT_AMPLITUDE * math.sin(2 * math.pi * t / HEIGHT_PERIOD)
    yaw = math.atan2(2 * w * b * math.cos(2 * w * t), w * a * math.cos(w * t))
    return x, y, z, yaw


def write(path, rate, seed):
    rng = random.Random(seed)
    rows = int(round(LENGTH * rate)) + 1
    with open(path, "w", newline="\n") as f:
        f.write("# SYNTHETIC flight log (not a real flight): figure eight, half-length 2 m,\n")
        f.write("# period 8 s, positions and yaw only, Gaussian noise 3 mm / 0.01 rad,\n")
        f.write(f"# {rate} Hz. Made by scripts/make_example_flights.py (seed {seed}).\n")
        f.write("t,px,py,pz,yaw\n")
        for k in range(rows):
            t = k / rate
            x, y, z, yaw = truth(t)
            x += rng.gauss(0, SIGMA_POSITION)
            y += rng.gauss(0, SIGMA_POSITION)
            z += rng.gauss(0, SIGMA_POSITION)
            yaw = math.remainder(yaw + rng.gauss(0, SIGMA_YAW), 2 * math.pi)
            f.write(f"{t:.3f},{x:.5f},{y:.5f},{z:.5f},{yaw:.5f}\n")


def main():
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    out = os.path.join(root, "datasets", "trajectories")
    os.makedirs(out, exist_ok=True)
    write(os.path.join(out, "synthetic_flight_20hz.csv"), 20, 20)
    write(os.path.join(out, "synthetic_flight_100hz.csv"), 100, 100)


if __name__ == "__main__":
    main()
