#!/usr/bin/env python3
"""An independent reader of epc artifacts (schema 1.x), with h5py and numpy only.

  inspect_artifact.py ARTIFACT [--controllers]

Checks the user-block header, every dataset digest listed in artifact_v1.json and every
problem hash, then prints one line per database and table (and, with --controllers, one
line per oriented controller). Exit status 0 when every check passes, 1 otherwise.

It shares no code with the C++ library: it is a second implementation of schema/README.md,
used by the unit tests to cross-check the writer and handy for looking into a file.
"""
import argparse
import json
import os
import struct
import sys

import h5py
import numpy as np

SCHEMA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "artifact_v1.json")
DTYPES = {"i8": "<i1", "i32": "<i4", "i64": "<i8", "f64": "<f8"}


class Fnv1a64:
    def __init__(self):
        self.h = 0xCBF29CE484222325

    def bytes(self, data):
        h = self.h
        for b in data:
            h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
        self.h = h

    def i64(self, v):
        self.bytes(struct.pack("<q", int(v)))

    def f64(self, v):
        self.bytes(struct.pack("<d", float(v)))

    def str(self, s):
        b = s.encode()
        self.i64(len(b))
        self.bytes(b)

    def matrix(self, m):
        m = np.asarray(m, dtype="<f8")
        self.i64(m.shape[0])
        self.i64(m.shape[1])
        self.bytes(np.ascontiguousarray(m.T).tobytes())  # column by column

    def vector(self, v):
        v = np.asarray(v, dtype="<f8")
        self.i64(v.size)
        self.bytes(v.tobytes())

    def hex(self):
        return format(self.h, "016x")


def fnv_hex(data):
    f = Fnv1a64()
    f.bytes(data)
    return f.hex()


def check_header(raw, schema):
    ub = schema["user_block"]
    if len(raw) < ub["size"]:
        return "file shorter than its header"
    magic, version, block, length, payload, header = struct.unpack_from("<8sIIQQQ", raw)
    if magic != ub["magic"].encode():
        return "bad magic"
    if version != ub["header_version"] or block != ub["size"]:
        return "unknown header version or user block size"
    if length != len(raw):
        return f"header gives {length} bytes, the file has {len(raw)}"
    if any(raw[40:block]):
        return "reserved header bytes are not zero"
    if header != int(fnv_hex(raw[:32]), 16):
        return "header digest mismatch"
    if payload != int(fnv_hex(raw[block:]), 16):
        return "payload digest mismatch"
    return None


def dataset_digest(ds, dtype):
    data = ds[()]
    if dtype == "string":
        return fnv_hex(np.asarray(data).tobytes())
    return fnv_hex(np.asarray(data, dtype=DTYPES[dtype]).tobytes())


def problem_hash(db):
    p, v, fb = db["problem"], db["vehicle"], db["fallback"]
    f = Fnv1a64()
    f.str("epc.problem.v1")
    f.str(db.attrs["model"].decode())
    f.f64(v["mass"][()])
    f.matrix(v["inertia"][()])
    f.f64(v["gravity"][()])
    nx, nu, N = (int(p[k][()]) for k in ("nx", "nu", "N"))
    f.i64(nx)
    f.i64(nu)
    f.i64(N)
    f.f64(p["dt"][()])
    f.matrix(p["A"][()])
    f.matrix(p["B"][()])
    xs = np.concatenate([[0], np.cumsum(p["state_row_counts"][()])]).astype(int)
    us = np.concatenate([[0], np.cumsum(p["input_row_counts"][()])]).astype(int)
    mx = xs[-1]
    Gx, gx, Gu, gu = p["Gx"][()], p["gx"][()], p["Gu"][()], p["gu"][()]
    meta = np.stack([p[k][()].astype(np.int64)
                     for k in ("row_side", "row_step", "row_box_index", "row_box_sign")], axis=1)
    for k in range(N):
        f.matrix(p["Q"][k])
        f.matrix(p["R"][k])
        f.matrix(Gx[xs[k]:xs[k + 1]].reshape(-1, nx))
        f.vector(gx[xs[k]:xs[k + 1]])
        f.matrix(Gu[us[k]:us[k + 1]].reshape(-1, nu))
        f.vector(gu[us[k]:us[k + 1]])
        for row in list(meta[xs[k]:xs[k + 1]]) + list(meta[mx + us[k]:mx + us[k + 1]]):
            for x in row:
                f.i64(x)
    f.i64(fb["horizon"][()])
    f.f64(fb["slack_weight"][()])
    f.i64(fb["max_iterations"][()])
    return f.hex()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("artifact")
    ap.add_argument("--controllers", action="store_true", help="list every controller")
    args = ap.parse_args()
    with open(SCHEMA, encoding="utf-8") as f:
        schema = json.load(f)
    with open(args.artifact, "rb") as f:
        raw = f.read()
    problems = []
    e = check_header(raw, schema)
    if e:
        print(f"{args.artifact}: header: {e}")
        return 1
    with h5py.File(args.artifact, "r") as f:
        version = f.attrs["epc_schema_version"].decode()
        if version.split(".")[0] != schema["version"].split(".")[0]:
            print(f"{args.artifact}: schema {version}, this reader reads {schema['version']}")
            return 1
        print(f"{args.artifact}: schema {version}, written by "
              f"{f.attrs['epc_generator'].decode()} at {f.attrs['created_utc'].decode()}")
        for name in (n.decode() for n in f.attrs["databases"]):
            db = f["databases"][name]
            roots = {"database": [db],
                     "table": [db["tables"][t] for t in sorted(db["tables"], key=int)]}
            file_minor = int(version.split(".")[1])
            for spec in schema["datasets"]:
                since = int(spec.get("since", "1.0").split(".")[1])
                for root in roots[spec["scope"]]:
                    if spec["path"] not in root and since > file_minor:
                        continue  # added by a newer minor version than the file's
                    ds = root[spec["path"]]
                    if dataset_digest(ds, spec["dtype"]) != ds.attrs["digest"].decode():
                        problems.append(f"{ds.name}: digest mismatch")
            h = problem_hash(db)
            if h != db.attrs["problem_hash"].decode():
                problems.append(f"{db.name}: problem hash {h}, attribute "
                                f"{db.attrs['problem_hash'].decode()}")
            print(f"  {name}: model {db.attrs['model'].decode()}, problem {h}, "
                  f"{len(roots['table'])} tables")
            for t, table in enumerate(roots["table"]):
                mirror = table["mirror"][()]
                act_off, rows = table["active_offsets"][()], table["active_rows"][()]
                visits = table["visits"][()]
                per_entry = 2 if mirror.size else 1
                print(f"    table {t}: {table['table_rows'][()]} rows, "
                      f"{table['table_vars'][()]} variables, {act_off.size - 1} entries, "
                      f"{visits.size} controllers{' (sign-symmetric)' if mirror.size else ''}")
                if not args.controllers:
                    continue
                for e in range(act_off.size - 1):
                    a = rows[act_off[e]:act_off[e + 1]]
                    for s in range(per_entry):
                        o = per_entry * e + s
                        active = a if s == 0 else mirror[a]
                        print(f"      controller {o}: rows {active.tolist()}, visits {visits[o]}")
    for p in problems:
        print(f"{args.artifact}: {p}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
