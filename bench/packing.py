#!/usr/bin/python3
"""Packing fraction of a bed in a z band, the same way for an lpbf stage file and a LIGGGHTS dump.

usage: packing.py FILE ZLO ZHI [--area AX,AY] [--profile BIN] [--coordination TOL]
FILE: .vtkhdf (lpbf; /particles/bed) or a LIGGGHTS custom dump with columns id radius x y z ...
Solid fraction = sum of exact sphere-slab intersection volumes / (box area x (ZHI - ZLO)); lengths in metres.
Prints: particles and solid fraction; with --profile BIN, a CSV of solid fraction in slices of BIN from ZLO to ZHI;
with --coordination TOL, also the mean number of touching neighbours per particle over the whole bed (gap at most
TOL x (r_i + r_j), x and y periodic over --area, the plane not counted): lpbf-deposit's coordination_number.
"""
import sys
import numpy as np


def read(path):
    if path.endswith(".vtkhdf") or path.endswith(".h5"):
        import h5py
        with h5py.File(path, "r") as f:
            b = f["particles/bed"]
            x = b["position/value"][()] if isinstance(b["position"], h5py.Group) else b["position"][()]
            r = b["radius/value"][()] if isinstance(b["radius"], h5py.Group) else b["radius"][()]
            st = b["state/value"][()] if isinstance(b["state"], h5py.Group) else b["state"][()]
            box = b["box/edges"][()] if "edges" in b["box"] else None
        return x, r, st, box
    rows = []
    with open(path) as f:
        lines = f.readlines()
    i = 0
    box = None
    while i < len(lines):
        if lines[i].startswith("ITEM: BOX BOUNDS"):
            box = [float(lines[i + k].split()[1]) - float(lines[i + k].split()[0]) for k in (1, 2, 3)]
            i += 4
            continue
        if lines[i].startswith("ITEM: ATOMS"):
            cols = lines[i].split()[2:]
            for line in lines[i + 1:]:
                if line.startswith("ITEM"):
                    break
                rows.append([float(v) for v in line.split()])
            break
        i += 1
    a = np.array(rows)
    ci = {c: k for k, c in enumerate(cols)}
    x = a[:, [ci["x"], ci["y"], ci["z"]]]
    r = a[:, ci["radius"]]
    return x, r, np.zeros(len(r), dtype=int), box


def slab(z, r, z0, z1):
    a = np.maximum(z0, z - r) - z
    b = np.minimum(z1, z + r) - z
    ok = b > a
    a, b, rr = a[ok], b[ok], r[ok]
    return np.sum(np.pi * (rr * rr * (b - a) - (b ** 3 - a ** 3) / 3.0))


def coordination(x, r, lx, ly, tol):
    from scipy.spatial import cKDTree
    p = x.copy()
    p[:, 0] %= lx
    p[:, 1] %= ly
    p[:, 2] -= p[:, 2].min()
    tree = cKDTree(p, boxsize=[lx, ly, 1e3])  # z far wider than the bed: not periodic in effect
    reach = 2.0 * r.max() * (1.0 + tol)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    d = p[j] - p[i]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 1] -= ly * np.round(d[:, 1] / ly)
    gap = np.linalg.norm(d, axis=1) - r[i] - r[j]
    return 2.0 * np.count_nonzero(gap <= tol * (r[i] + r[j])) / len(r)


def main():
    path, z0, z1 = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    area, ax, ay = None, None, None
    for k, arg in enumerate(sys.argv):
        if arg == "--area":
            ax, ay = (float(v) for v in sys.argv[k + 1].split(","))
            area = ax * ay
    x, r, st, box = read(path)
    if area is None:
        area = 1e-6
    if "--profile" in sys.argv:
        b = float(sys.argv[sys.argv.index("--profile") + 1])
        print("z_m,solid_fraction")
        z = z0
        while z < z1 - 1e-15:
            print(f"{z + b / 2:.4e},{slab(x[:, 2], r, z, z + b) / (area * b):.4f}")
            z += b
        return
    phi = slab(x[:, 2], r, z0, z1) / (area * (z1 - z0))
    line = f"particles {len(r)} packing {phi:.4f} band {z0:g} {z1:g}"
    if "--coordination" in sys.argv:
        tol = float(sys.argv[sys.argv.index("--coordination") + 1])
        if ax is None:
            sys.exit("packing.py: --coordination needs --area AX,AY (the periodic x and y lengths)")
        line += f" coordination {coordination(x, r, ax, ay, tol):.3f}"
    print(line)


if __name__ == "__main__":
    main()
