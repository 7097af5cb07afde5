#!/usr/bin/env python3
"""Mean 3-D tracking error [cm] of each flight time series written by `epc experiment --csv DIR`.

usage: scripts/mean_error.py DIR
"""
import csv
import glob
import math
import os
import sys

if len(sys.argv) != 2 or not os.path.isdir(sys.argv[1]):
    sys.exit("usage: mean_error.py DIR (a folder of epc experiment --csv time series)")
files = sorted(glob.glob(os.path.join(sys.argv[1], "*.csv")))
if not files:
    sys.exit(f"mean_error.py: {sys.argv[1]}: no .csv time series")
for path in files:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows or "x_ref" not in rows[0]:
        sys.exit(f"mean_error.py: {path}: expected the columns t,x,y,z,x_ref,y_ref,z_ref,...")
    err = [math.sqrt(sum((float(r[a]) - float(r[a + "_ref"])) ** 2 for a in "xyz")) for r in rows]
    print(f"{os.path.basename(path)[:-4]:<50} {100 * sum(err) / len(err):8.2f}")
