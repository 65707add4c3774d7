#!/usr/bin/python3
"""CalculiX reference solution for the stress stage's validation.

A block x in [0,Lx], y in [0,Ly], z in [0,Lz] (SI: m, Pa, K), linear elastic isotropic (E, nu) with thermal
expansion alpha (*EXPANSION, ZERO = T0), its bottom face z = 0 fully clamped (z = Z with --clamp-z Z: the meshed
block is [Z, Lz] and every point below is still the whole block's), cooled uniformly from T0
(*INITIAL CONDITIONS, TYPE=TEMPERATURE) to T1 (*TEMPERATURE in one static step). The structured mesh of
20-node hexahedra (C3D20R by default, --element C3D20 for full integration) is built here by hand, ccx is run in
a temporary directory and its results are read from the .dat file (*NODE PRINT U, *EL PRINT S and COORD: the
stresses and coordinates of the integration points, 7 digits) and the .frd file (*EL FILE S: the nodal
stresses that ccx extrapolates from the integration points and averages over the elements at a node).

Reported (JSON on stdout, or --output FILE), for the mesh asked for and for one with half the divisions:
  centre_von_mises_Pa          von Mises of the stress at (Lx/2, Ly/2, Lz/2): ccx's nodal stresses (.frd)
                               interpolated with the element's 20 shape functions (the node's own value when the
                               centre is a node, as with even divisions)
  centre_von_mises_ip_fit_Pa   cross-check: a least-squares quadratic fitted to the integration-point stresses
                               within 1.5 element sizes of the centre, evaluated there
  centre_sphere_von_mises_Pa   von Mises of the volume-average stress tensor over the sphere of radius
                               --sphere-radius about the centre: the integration-point stresses, each weighted by
                               the volume inside the sphere of its own cell (the part of its element that its
                               Gauss weight stands for: the element cut at the midpoints between the points,
                               in the ratio of the Gauss weights; cells cut by the sphere's surface sampled on
                               a 16x16x16 grid)
  centre_sphere_von_mises_nodal_Pa  cross-check: the nodal stress field interpolated as above and integrated over
                               the sphere by a spherical product rule (Gauss in r and cos(theta), trapezoid in phi)
  top_centre_displacement_m    [ux, uy, uz] at (Lx/2, Ly/2, Lz) (nodal displacements, shape functions)
  top_corner_displacement_m    [ux, uy, uz] at (Lx, Ly, Lz)
  mesh_change_percent          100 (fine - coarse) / fine: centre and sphere von Mises, top-centre and corner uz

--selftest checks the model against closed forms and exits non-zero when one fails:
  (a) free contraction of the default block (4 x 4 x 2 elements), the clamp replaced by a 3-2-1 support (one node
      fixed in x, y, z, one in y, z, one in z): the strain fitted to all the nodal displacements must be
      alpha (T1 - T0) in every direction and the shear strains zero, within 1e-6 relative; the displacement
      interpolated at the top corner and at 50 random points must be alpha (T1 - T0) x within 1e-6 relative;
      every stress (integration points and nodes) below 1e-6 E alpha |T1 - T0|;
  (b) bars of 1.0 x 0.1 x 0.1 mm (20 x 2 x 2 elements) and 2.0 x 0.1 x 0.1 mm (40 x 2 x 2) with both end faces
      fully clamped: sigma_xx at the middle and its mean over the middle section must be E alpha (T0 - T1)
      within 5 % (the lateral clamp at the ends raises it by an end effect ~ width / length), sigma_yy and
      sigma_zz there below 1 %, and the value extrapolated to an infinitely long bar (2 x 2 mm - 1 mm) within
      0.5 %.

usage: stress_calculix.py [--size Lx,Ly,Lz] [--E E] [--nu NU] [--alpha ALPHA] [--T0 T0] [--T1 T1]
                          [--divisions nx,ny,nz] [--element C3D20R|C3D20] [--sphere-radius R]
                          [--clamp-z Z] [--output FILE] [--keep DIR] [--selftest]
Needs ccx (Debian: calculix-ccx, in scripts/install-deps.sh) and numpy.
"""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

PROG = "stress_calculix.py"


class Failure(Exception):
    pass


def die(message):
    print(f"{PROG}: error: {message}", file=sys.stderr)
    sys.exit(1)


# ----------------------------------------------------------------------------------------------------------------
# Mesh: structured grid of 20-node hexahedra
# ----------------------------------------------------------------------------------------------------------------

# Abaqus / CalculiX C3D20 node order, as offsets on the grid of half-element steps (0, 1, 2) in x, y, z.
HEX20_OFFSETS = np.array([
    (0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0), (0, 0, 2), (2, 0, 2), (2, 2, 2), (0, 2, 2),
    (1, 0, 0), (2, 1, 0), (1, 2, 0), (0, 1, 0),
    (1, 0, 2), (2, 1, 2), (1, 2, 2), (0, 1, 2),
    (0, 0, 1), (2, 0, 1), (2, 2, 1), (0, 2, 1),
])
HEX20_NAT = HEX20_OFFSETS - 1  # natural coordinates of the 20 nodes, in {-1, 0, 1}


def hex20_shape(xi):
    """Serendipity shape functions of the 20-node hexahedron at natural points xi (n, 3) -> (n, 20)."""
    xi = np.atleast_2d(xi)
    x, y, z = xi[:, 0:1], xi[:, 1:2], xi[:, 2:3]
    xn, yn, zn = HEX20_NAT[:, 0], HEX20_NAT[:, 1], HEX20_NAT[:, 2]
    N = np.empty((xi.shape[0], 20))
    corner = (xn != 0) & (yn != 0) & (zn != 0)
    c = np.where(corner)[0]
    N[:, c] = (0.125 * (1 + x * xn[c]) * (1 + y * yn[c]) * (1 + z * zn[c])
               * (x * xn[c] + y * yn[c] + z * zn[c] - 2))
    for axis in range(3):
        m = np.where(HEX20_NAT[:, axis] == 0)[0]
        others = [a for a in range(3) if a != axis]
        t = xi[:, axis:axis + 1]
        a, b = xi[:, others[0]:others[0] + 1], xi[:, others[1]:others[1] + 1]
        N[:, m] = (0.25 * (1 - t * t) * (1 + a * HEX20_NAT[m, others[0]])
                   * (1 + b * HEX20_NAT[m, others[1]]))
    return N


class Mesh:
    """Structured nx x ny x nz mesh of 20-node bricks on [0,Lx] x [0,Ly] x [0,Lz]."""

    def __init__(self, size, divisions):
        self.size = np.array(size, dtype=float)
        self.div = np.array(divisions, dtype=int)
        self.bounds = []  # element boundaries along each axis (uniform)
        for a in range(3):
            b = np.arange(self.div[a] + 1) * (self.size[a] / self.div[a])
            b[-1] = self.size[a]
            self.bounds.append(b)
        self.axes = []  # node coordinates along each axis: boundaries and element midpoints
        for b in self.bounds:
            g = np.empty(2 * b.size - 1)
            g[0::2] = b
            g[1::2] = 0.5 * (b[:-1] + b[1:])
            self.axes.append(g)
        nx, ny, nz = self.div
        gx, gy, gz = 2 * nx + 1, 2 * ny + 1, 2 * nz + 1
        I, J, K = np.meshgrid(np.arange(gx), np.arange(gy), np.arange(gz), indexing="ij")
        used = ((I % 2) + (J % 2) + (K % 2)) <= 1  # corners and edge midpoints only
        self.grid_id = np.zeros((gx, gy, gz), dtype=np.int64)
        # node ids in order x fastest, then y, then z
        order = np.argsort((K * gy * gx + J * gx + I)[used], kind="stable")
        ids = np.empty(order.size, dtype=np.int64)
        ids[order] = np.arange(1, order.size + 1)
        self.grid_id[used] = ids
        n = order.size
        self.ijk = np.empty((n, 3), dtype=np.int64)
        self.ijk[ids - 1] = np.stack([I[used], J[used], K[used]], axis=1)
        self.coords = np.stack([self.axes[a][self.ijk[:, a]] for a in range(3)], axis=1)
        ex, ey, ez = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
        ex, ey, ez = (v.transpose(2, 1, 0).ravel() for v in (ex, ey, ez))  # element ids x fastest
        base = np.stack([2 * ex, 2 * ey, 2 * ez], axis=1)
        conn_ijk = base[:, None, :] + HEX20_OFFSETS[None, :, :]
        self.conn = self.grid_id[conn_ijk[..., 0], conn_ijk[..., 1], conn_ijk[..., 2]]  # (ne, 20), 1-based
        self.elem_ijk = np.stack([ex, ey, ez], axis=1)
        self.elem_lo = np.stack([self.bounds[a][self.elem_ijk[:, a]] for a in range(3)], axis=1)
        self.elem_h = np.stack([np.diff(self.bounds[a])[self.elem_ijk[:, a]] for a in range(3)], axis=1)
        assert (self.conn > 0).all()

    @property
    def n_nodes(self):
        return self.coords.shape[0]

    @property
    def n_elements(self):
        return self.conn.shape[0]

    def element_id(self, e_ijk):
        nx, ny, _ = self.div
        return 1 + e_ijk[..., 0] + nx * (e_ijk[..., 1] + ny * e_ijk[..., 2])

    def locate(self, points):
        """Element (0-based index) and natural coordinates of each point (n, 3); points on faces go to the
        lower element unless at the block's upper face."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        e = np.stack([np.clip(np.searchsorted(self.bounds[a], p[:, a], side="right") - 1, 0, self.div[a] - 1)
                      for a in range(3)], axis=1)
        elem = self.element_id(e) - 1
        xi = 2.0 * (p - self.elem_lo[elem]) / self.elem_h[elem] - 1.0
        return elem, xi

    def interpolate(self, nodal, points):
        """Nodal field (n_nodes, m) interpolated with the shape functions at points (k, 3) -> (k, m)."""
        elem, xi = self.locate(points)
        N = hex20_shape(xi)
        vals = nodal[self.conn[elem] - 1]  # (k, 20, m)
        return np.einsum("kn,knm->km", N, vals)

    def nodes_where(self, mask):
        return np.where(mask)[0] + 1

    def node_at(self, point):
        d = np.linalg.norm(self.coords - np.asarray(point, dtype=float), axis=1)
        i = int(np.argmin(d))
        if d[i] > 1e-9 * float(np.max(self.size)):
            raise Failure(f"no node at {point}")
        return i + 1


# ----------------------------------------------------------------------------------------------------------------
# CalculiX input deck
# ----------------------------------------------------------------------------------------------------------------

def id_lines(ids, per_line=16):
    ids = [int(i) for i in ids]
    return "\n".join(",".join(str(i) for i in ids[k:k + per_line]) for k in range(0, len(ids), per_line))


def write_inp(path, mesh, mat, bc, element):
    """bc: 'clamp_bottom' (z = 0 fully clamped), 'free_321' (3-2-1 support), 'clamp_x_ends' (x = 0, Lx)."""
    E, nu, alpha, T0, T1 = mat["E"], mat["nu"], mat["alpha"], mat["T0"], mat["T1"]
    out = ["** lpbf stress-stage validation: " + bc + ", written by pipelines/stress_calculix.py",
           "*HEADING", f"lpbf stress validation {bc} {element} {mesh.div.tolist()}", "*NODE"]
    out.extend(f"{i + 1},{x:.13e},{y:.13e},{z:.13e}" for i, (x, y, z) in enumerate(mesh.coords))
    out.append(f"*ELEMENT,TYPE={element},ELSET=EALL")
    for e, c in enumerate(mesh.conn):
        out.append(f"{e + 1}," + ",".join(str(v) for v in c[:15]) + ",")
        out.append(",".join(str(v) for v in c[15:]))
    out.append("*NSET,NSET=NALL,GENERATE")
    out.append(f"1,{mesh.n_nodes},1")
    L = mesh.size
    tol = 1e-9 * float(np.max(L))
    if bc == "clamp_bottom":
        out += ["*NSET,NSET=NFIX", id_lines(mesh.nodes_where(np.abs(mesh.coords[:, 2]) < tol))]
        bnd = ["NFIX,1,3"]
    elif bc == "clamp_x_ends":
        ends = (np.abs(mesh.coords[:, 0]) < tol) | (np.abs(mesh.coords[:, 0] - L[0]) < tol)
        out += ["*NSET,NSET=NFIX", id_lines(mesh.nodes_where(ends))]
        bnd = ["NFIX,1,3"]
    elif bc == "free_321":
        a = mesh.node_at((0, 0, 0))
        b = mesh.node_at((L[0], 0, 0))
        c = mesh.node_at((0, L[1], 0))
        bnd = [f"{a},1,3", f"{b},2,3", f"{c},3,3"]
    else:
        raise ValueError(bc)
    out += ["*MATERIAL,NAME=STEEL", "*ELASTIC", f"{E:.13e},{nu:.13e}",
            f"*EXPANSION,ZERO={T0:.13e}", f"{alpha:.13e}",
            "*SOLID SECTION,ELSET=EALL,MATERIAL=STEEL",
            "*INITIAL CONDITIONS,TYPE=TEMPERATURE", f"NALL,{T0:.13e}",
            "*BOUNDARY"] + bnd + [
            "*STEP", "*STATIC", "*TEMPERATURE", f"NALL,{T1:.13e}",
            "*NODE PRINT,NSET=NALL", "U",
            "*EL PRINT,ELSET=EALL", "S,COORD",
            "*NODE FILE", "U",
            "*EL FILE", "S",
            "*END STEP", ""]
    with open(path, "w") as f:
        f.write("\n".join(out))


# ----------------------------------------------------------------------------------------------------------------
# Running ccx and reading its results
# ----------------------------------------------------------------------------------------------------------------

def ccx_path():
    path = shutil.which("ccx")
    if path is None:
        die("ccx (CalculiX) is not installed or not on PATH; install it with "
            "'apt-get install calculix-ccx' (listed in scripts/install-deps.sh)")
    return path


def ccx_version(ccx):
    try:
        r = subprocess.run([ccx, "-v"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        die(f"cannot run '{ccx} -v': {exc}")
    m = re.search(r"Version\s+([0-9][\w.]*)", r.stdout + r.stderr)
    return m.group(1) if m else "unknown"


_FORTRAN_EXP = re.compile(r"(\d)([-+]\d{3})$")


def to_float(word):
    try:
        return float(word)
    except ValueError:
        return float(_FORTRAN_EXP.sub(r"\1E\2", word))  # 1.234567-100 (Fortran drops the E)


def read_dat(path):
    """Displacements by node, integration-point stresses and coordinates by (element, point)."""
    blocks = {"disp": [], "stress": [], "coord": []}
    current = None
    with open(path) as f:
        for line in f:
            words = line.split()
            if not words:
                continue
            head = line.strip().lower()
            if head.startswith("displacements"):
                current = "disp"
                continue
            if head.startswith("stresses"):
                current = "stress"
                continue
            if head.startswith("global coordinates"):
                current = "coord"
                continue
            if not words[0].lstrip("-").isdigit():
                current = None
                continue
            if current is not None:
                blocks[current].append([to_float(w) for w in words])
    res = {}
    for k, rows in blocks.items():
        if not rows:
            raise Failure(f"{os.path.basename(path)}: no '{k}' block")
        res[k] = np.array(rows)
    return res


_FRD_VALUE = re.compile(r"[-+ ]?\d\.\d+(?:E[-+]?\d+|[-+]\d{3})", re.IGNORECASE)


def read_frd_stress(path, n_nodes):
    """Nodal stresses (SXX SYY SZZ SXY SYZ SZX in the .frd) of the last STRESS block -> (n, 6) in the order
    xx, yy, zz, xy, xz, yz."""
    S = None
    current = None
    with open(path) as f:
        for line in f:
            if line.startswith(" -4"):
                name = line.split()[1]
                current = np.full((n_nodes, 6), np.nan) if name == "STRESS" else None
                if current is not None:
                    S = current
                continue
            if current is None:
                continue
            if line.startswith(" -3"):
                current = None
                continue
            if line.startswith(" -1"):
                m = re.match(r" -1\s*(\d+)", line)
                node = int(m.group(1))
                vals = [to_float(v.strip()) for v in _FRD_VALUE.findall(line[m.end():])]
                if len(vals) < 6:
                    raise Failure(f"{os.path.basename(path)}: cannot read the stress line '{line.rstrip()}'")
                current[node - 1] = vals[:6]
    if S is None or np.isnan(S).any():
        raise Failure(f"{os.path.basename(path)}: no complete STRESS block")
    xx, yy, zz, xy, yz, zx = S.T
    return np.stack([xx, yy, zz, xy, zx, yz], axis=1)


def run_ccx(ccx, workdir, job, keep=None):
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    t0 = time.monotonic()
    try:
        r = subprocess.run([ccx, "-i", job], cwd=workdir, capture_output=True, text=True, env=env)
    except OSError as exc:
        die(f"cannot run ccx: {exc}")
    wall = time.monotonic() - t0
    log = r.stdout + r.stderr
    with open(os.path.join(workdir, job + ".log"), "w") as f:
        f.write(log)
    if keep:
        os.makedirs(keep, exist_ok=True)
        for ext in (".inp", ".dat", ".frd", ".log"):
            src = os.path.join(workdir, job + ext)
            if os.path.exists(src):
                shutil.copy(src, os.path.join(keep, job + ext))
    errors = [l.strip() for l in log.splitlines() if "*ERROR" in l]
    dat = os.path.join(workdir, job + ".dat")
    frd = os.path.join(workdir, job + ".frd")
    if r.returncode != 0 or errors or not os.path.exists(dat) or not os.path.exists(frd):
        tail = "\n".join(log.strip().splitlines()[-15:])
        die(f"ccx failed on {job}.inp (exit code {r.returncode})"
            + (f": {errors[0]}" if errors else "") + f"\n--- last lines of ccx's output ---\n{tail}")
    return dat, frd, wall


# ----------------------------------------------------------------------------------------------------------------
# Post-processing
# ----------------------------------------------------------------------------------------------------------------

def von_mises(s):
    """s (..., 6) in the order xx, yy, zz, xy, xz, yz."""
    s = np.asarray(s, dtype=float)
    xx, yy, zz, xy, xz, yz = (s[..., i] for i in range(6))
    return np.sqrt(0.5 * ((xx - yy) ** 2 + (yy - zz) ** 2 + (zz - xx) ** 2) + 3.0 * (xy ** 2 + xz ** 2 + yz ** 2))


def tensor_dict(s):
    return {k: float(v) for k, v in zip(("xx", "yy", "zz", "xy", "xz", "yz"), s)}


class Solution:
    def __init__(self, mesh, dat, frd, element):
        self.mesh = mesh
        d = read_dat(dat)
        disp = d["disp"]
        if disp.shape[0] != mesh.n_nodes:
            raise Failure(f"{disp.shape[0]} displacements for {mesh.n_nodes} nodes")
        self.u = np.empty((mesh.n_nodes, 3))
        self.u[disp[:, 0].astype(int) - 1] = disp[:, 1:4]
        st, co = d["stress"], d["coord"]
        if st.shape[0] != co.shape[0] or not np.array_equal(st[:, :2], co[:, :2]):
            raise Failure("integration-point stresses and coordinates do not match")
        self.ip_elem = st[:, 0].astype(int) - 1
        self.ip_stress = st[:, 2:8]  # xx yy zz xy xz yz
        self.ip_xyz = co[:, 2:5]
        npts = {"C3D20R": 8, "C3D20": 27}[element]
        if st.shape[0] != npts * mesh.n_elements:
            raise Failure(f"{st.shape[0]} integration points for {mesh.n_elements} {element} elements")
        self.npts = npts
        self.nodal_stress = read_frd_stress(frd, mesh.n_nodes)
        self._ip_cells()

    def _ip_cells(self):
        """Each integration point's cell: the part of its element its Gauss weight stands for."""
        m = self.mesh
        lo, h = m.elem_lo[self.ip_elem], m.elem_h[self.ip_elem]
        xi = 2.0 * (self.ip_xyz - lo) / h - 1.0
        if self.npts == 27:
            g = math.sqrt(0.6)
            idx = np.where(xi < -0.5 * g, 0, np.where(xi > 0.5 * g, 2, 1))
            bounds = np.array([-1.0, -4.0 / 9.0, 4.0 / 9.0, 1.0])  # weights 5/9, 8/9, 5/9
            if np.abs(np.abs(xi) - np.where(idx == 1, 0.0, g)).max() > 1e-4:
                raise Failure("unexpected integration-point positions (3-point Gauss rule expected)")
        else:
            g = 1.0 / math.sqrt(3.0)
            idx = np.where(xi < 0, 0, 1)
            bounds = np.array([-1.0, 0.0, 1.0])
            if np.abs(np.abs(xi) - g).max() > 1e-4:
                raise Failure("unexpected integration-point positions (2-point Gauss rule expected)")
        self.cell_lo = lo + (bounds[idx] + 1.0) / 2.0 * h
        self.cell_hi = lo + (bounds[idx + 1] + 1.0) / 2.0 * h
        vol = np.prod(self.cell_hi - self.cell_lo, axis=1)
        if abs(vol.sum() / np.prod(m.size) - 1.0) > 1e-9:
            raise Failure("integration-point cells do not fill the block")

    def displacement(self, point):
        return self.mesh.interpolate(self.u, [point])[0]

    def nodal_stress_at(self, point):
        return self.mesh.interpolate(self.nodal_stress, [point])[0]

    def ip_fit_stress_at(self, point):
        """Least-squares full quadratic through the integration-point stresses within 1.5 element sizes (the
        largest side of the element at point) of point."""
        elem, _ = self.mesh.locate([point])
        rho = 1.5 * float(np.max(self.mesh.elem_h[elem[0]]))
        d = (self.ip_xyz - np.asarray(point)) / rho
        sel = np.linalg.norm(d, axis=1) <= 1.0
        x, y, z = d[sel].T
        A = np.stack([np.ones_like(x), x, y, z, x * x, y * y, z * z, x * y, y * z, z * x], axis=1)
        if sel.sum() < 2 * A.shape[1]:
            raise Failure("too few integration points near the centre for the fit")
        coef, *_ = np.linalg.lstsq(A, self.ip_stress[sel], rcond=None)
        return coef[0], int(sel.sum())

    def sphere_average_ip(self, centre, radius, samples=16):
        """Volume-average stress over the sphere: integration-point stresses weighted by the volume of their cell
        inside the sphere (cells partly inside sampled at samples^3 midpoints)."""
        c = np.asarray(centre, dtype=float)
        lo, hi = self.cell_lo - c, self.cell_hi - c
        nearest = np.clip(0.0, lo, hi)
        far = np.maximum(np.abs(lo), np.abs(hi))
        r2 = radius * radius
        inside = (far ** 2).sum(axis=1) <= r2
        touching = (nearest ** 2).sum(axis=1) < r2
        partial = touching & ~inside
        w = np.zeros(lo.shape[0])
        vol = np.prod(hi - lo, axis=1)
        w[inside] = vol[inside]
        t = (np.arange(samples) + 0.5) / samples
        T = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
        for i in np.where(partial)[0]:
            p = lo[i] + T * (hi[i] - lo[i])
            w[i] = vol[i] * np.count_nonzero((p ** 2).sum(axis=1) <= r2) / T.shape[0]
        exact = 4.0 / 3.0 * math.pi * radius ** 3
        return (w[:, None] * self.ip_stress).sum(axis=0) / w.sum(), float(w.sum() / exact), int(np.count_nonzero(w))

    def sphere_average_nodal(self, centre, radius, nr=16, nt=16, nphi=32):
        """Volume-average over the sphere of the nodal stress field (shape-function interpolation), by Gauss in r
        (weight r^2) and cos(theta) and the trapezoid rule in phi."""
        xr, wr = np.polynomial.legendre.leggauss(nr)
        r = 0.5 * radius * (xr + 1.0)
        wr = 0.5 * radius * wr * r * r
        ct, wt = np.polynomial.legendre.leggauss(nt)
        phi = 2.0 * math.pi * np.arange(nphi) / nphi
        wp = np.full(nphi, 2.0 * math.pi / nphi)
        R, CT, PH = np.meshgrid(r, ct, phi, indexing="ij")
        W = (wr[:, None, None] * wt[None, :, None] * wp[None, None, :]).ravel()
        ST = np.sqrt(1.0 - CT * CT)
        pts = np.stack([R * ST * np.cos(PH), R * ST * np.sin(PH), R * CT], axis=-1).reshape(-1, 3) + centre
        s = self.mesh.interpolate(self.nodal_stress, pts)
        return (W[:, None] * s).sum(axis=0) / W.sum()


def solve(ccx, workdir, job, size, divisions, mat, bc, element, keep=None):
    mesh = Mesh(size, divisions)
    write_inp(os.path.join(workdir, job + ".inp"), mesh, mat, bc, element)
    dat, frd, wall = run_ccx(ccx, workdir, job, keep)
    try:
        sol = Solution(mesh, dat, frd, element)
    except Failure as exc:
        die(f"cannot read ccx's results of {job}: {exc}")
    return sol, wall


def block_results(sol, wall, radius, clamp_z=0.0):
    """The block's results at the points of the whole block [0, Lz]; the mesh spans [clamp_z, Lz] (its own
    coordinates start at 0), so every point is shifted down by clamp_z."""
    m = sol.mesh
    shift = np.array([0.0, 0.0, clamp_z])
    L = m.size + shift
    centre = L / 2.0 - shift
    s_c = sol.nodal_stress_at(centre)
    s_fit, n_fit = sol.ip_fit_stress_at(centre)
    s_sph, vol_ratio, n_ip = sol.sphere_average_ip(centre, radius)
    s_sph_n = sol.sphere_average_nodal(centre, radius)
    return {
        "divisions": m.div.tolist(),
        "element_size_m": m.elem_h[m.locate([centre])[0][0]].tolist(),
        "nodes": m.n_nodes,
        "elements": m.n_elements,
        "equations": 3 * m.n_nodes,
        "centre_m": (centre + shift).tolist(),
        "centre_von_mises_Pa": float(von_mises(s_c)),
        "centre_stress_Pa": tensor_dict(s_c),
        "centre_von_mises_ip_fit_Pa": float(von_mises(s_fit)),
        "centre_ip_fit_points": n_fit,
        "centre_sphere_von_mises_Pa": float(von_mises(s_sph)),
        "centre_sphere_stress_Pa": tensor_dict(s_sph),
        "centre_sphere_integration_points": n_ip,
        "centre_sphere_volume_ratio": vol_ratio,
        "centre_sphere_von_mises_nodal_Pa": float(von_mises(s_sph_n)),
        "top_centre_displacement_m": sol.displacement((L[0] / 2, L[1] / 2, L[2] - clamp_z)).tolist(),
        "top_corner_displacement_m": sol.displacement((L[0], L[1], L[2] - clamp_z)).tolist(),
        "max_abs_nodal_von_mises_Pa": float(von_mises(sol.nodal_stress).max()),
        "ccx_wall_time_s": round(wall, 3),
    }


# ----------------------------------------------------------------------------------------------------------------
# Self-test against closed forms
# ----------------------------------------------------------------------------------------------------------------

def selftest(ccx, workdir, mat, element, keep):
    dT = mat["T1"] - mat["T0"]
    eth = mat["alpha"] * dT
    s_ref = mat["E"] * abs(eth)
    report = {"element": element, "E_alpha_dT_Pa": mat["E"] * mat["alpha"] * (mat["T0"] - mat["T1"])}
    ok = True

    # (a) free contraction under a statically determinate 3-2-1 support
    size = (0.6e-3, 0.6e-3, 0.3e-3)
    sol, wall = solve(ccx, workdir, "selftest_free", size, (4, 4, 2), mat, "free_321", element, keep)
    X = sol.mesh.coords
    A = np.hstack([np.ones((X.shape[0], 1)), X])  # u_i = c_i + G_ij x_j
    G = np.linalg.lstsq(A, sol.u, rcond=None)[0][1:].T
    eps = 0.5 * (G + G.T)
    rel_normal = float(np.abs(np.diag(eps) / eth - 1.0).max())
    rel_shear = float(np.abs(eps[~np.eye(3, dtype=bool)]).max() / abs(eth))
    corner = sol.displacement(size)
    rel_corner = float(np.abs(corner / (eth * np.array(size)) - 1.0).max())
    rng = np.random.default_rng(1)
    pts = rng.random((50, 3)) * np.array(size)
    u_pts = sol.mesh.interpolate(sol.u, pts)
    rel_pts = float(np.abs(u_pts - eth * pts).max() / (abs(eth) * max(size)))
    smax = float(max(np.abs(sol.ip_stress).max(), np.abs(sol.nodal_stress).max()))
    a_ok = rel_normal < 1e-6 and rel_shear < 1e-6 and rel_corner < 1e-6 and rel_pts < 1e-6 and smax < 1e-6 * s_ref
    ok &= a_ok
    report["a_free_contraction"] = {
        "size_m": list(size), "divisions": [4, 4, 2], "support": "3-2-1",
        "expected_strain": eth,
        "fitted_strain_diagonal": np.diag(eps).tolist(),
        "max_rel_error_normal_strain": rel_normal,
        "max_shear_strain_over_expected": rel_shear,
        "top_corner_displacement_m": corner.tolist(),
        "max_rel_error_top_corner_displacement": rel_corner,
        "max_error_interpolated_displacement_50_points_over_expected_max": rel_pts,
        "max_abs_stress_Pa": smax,
        "max_abs_stress_over_E_alpha_dT": smax / s_ref,
        "pass": bool(a_ok), "ccx_wall_time_s": round(wall, 3)}

    # (b) bars with both end faces clamped: sigma_xx = -E alpha dT away from the ends. The lateral clamp at the
    # ends raises the middle's stress by an end effect that scales as (width / length): checked on 1 mm and 2 mm.
    sig_ref = -mat["E"] * eth
    bars = []
    for length, div in ((1.0e-3, (20, 2, 2)), (2.0e-3, (40, 2, 2))):
        size = (length, 0.1e-3, 0.1e-3)
        sol, wall = solve(ccx, workdir, f"selftest_bar_{length * 1e3:g}mm", size, div, mat, "clamp_x_ends",
                          element, keep)
        mid = np.array(size) / 2.0
        s_mid = sol.nodal_stress_at(mid)
        # mean of sigma_xx over the middle section x = L/2: 4 x 4 Gauss points on each element's face
        g, wg = np.polynomial.legendre.leggauss(4)
        hy, hz = size[1] / div[1], size[2] / div[2]
        pts, wts = [], []
        for j in range(div[1]):
            for k in range(div[2]):
                for a, wa in zip(g, wg):
                    for b, wb in zip(g, wg):
                        pts.append((mid[0], (j + 0.5 * (a + 1)) * hy, (k + 0.5 * (b + 1)) * hz))
                        wts.append(wa * wb)
        sec = sol.mesh.interpolate(sol.nodal_stress, np.array(pts))
        sxx_mean = float(np.dot(wts, sec[:, 0]) / np.sum(wts))
        bars.append({
            "size_m": list(size), "divisions": list(div), "support": "both end faces x = 0, L fully clamped",
            "expected_sigma_xx_Pa": sig_ref,
            "middle_stress_Pa": tensor_dict(s_mid),
            "middle_sigma_xx_rel_error": float(s_mid[0] / sig_ref - 1.0),
            "middle_section_mean_sigma_xx_Pa": sxx_mean,
            "middle_section_mean_rel_error": float(sxx_mean / sig_ref - 1.0),
            "middle_lateral_stress_over_expected": float(max(abs(s_mid[1]), abs(s_mid[2])) / abs(sig_ref)),
            "ccx_wall_time_s": round(wall, 3)})
    e1, e2 = bars[0]["middle_sigma_xx_rel_error"], bars[1]["middle_sigma_xx_rel_error"]
    extrapolated = 2.0 * e2 - e1  # error ~ c (width / length): remove it
    b_ok = (all(abs(b["middle_sigma_xx_rel_error"]) < 0.05 and abs(b["middle_section_mean_rel_error"]) < 0.05
                and b["middle_lateral_stress_over_expected"] < 0.01 for b in bars)
            and abs(extrapolated) < 0.005)
    ok &= b_ok
    report["b_clamped_bar"] = {
        "bars": bars,
        "tolerance": "middle sigma_xx and section mean within 5 %, lateral stresses below 1 %, the value "
                     "extrapolated to an infinitely long bar within 0.5 %",
        "end_effect_ratio_1mm_over_2mm": e1 / e2 if e2 != 0 else None,
        "extrapolated_long_bar_rel_error": extrapolated,
        "pass": bool(b_ok)}
    report["pass"] = bool(ok)
    return report, ok


# ----------------------------------------------------------------------------------------------------------------

def triple(text, kind, name):
    try:
        vals = [kind(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected three comma-separated numbers, got '{text}'")
    if len(vals) != 3 or any(v <= 0 for v in vals):
        raise argparse.ArgumentTypeError(f"{name}: expected three positive numbers, got '{text}'")
    return tuple(vals)


def main():
    ap = argparse.ArgumentParser(prog=PROG, description="CalculiX reference solution of a bottom-clamped block "
                                 "cooled uniformly (lpbf stress-stage validation).")
    ap.add_argument("--size", type=lambda t: triple(t, float, "--size"), default=(0.6e-3, 0.6e-3, 0.3e-3),
                    metavar="Lx,Ly,Lz", help="block size, m (default 0.6e-3,0.6e-3,0.3e-3)")
    ap.add_argument("--E", type=float, default=193e9, help="Young's modulus, Pa (default 193e9)")
    ap.add_argument("--nu", type=float, default=0.30, help="Poisson's ratio (default 0.30)")
    ap.add_argument("--alpha", type=float, default=15.9e-6, help="thermal expansion, 1/K (default 15.9e-6)")
    ap.add_argument("--T0", type=float, default=393.0, help="initial (stress-free) temperature, K (default 393)")
    ap.add_argument("--T1", type=float, default=293.0, help="final temperature, K (default 293)")
    ap.add_argument("--divisions", type=lambda t: triple(t, int, "--divisions"), default=(16, 16, 8),
                    metavar="nx,ny,nz", help="elements along x, y, z of the fine mesh (default 16,16,8); the "
                    "coarse mesh has half as many")
    ap.add_argument("--element", choices=("C3D20R", "C3D20"), default="C3D20R",
                    help="20-node brick, reduced (2x2x2) or full (3x3x3) integration (default C3D20R)")
    ap.add_argument("--sphere-radius", type=float, default=0.06e-3, help="radius of the averaging sphere about "
                    "the centre, m (default 0.06e-3)")
    ap.add_argument("--clamp-z", type=float, default=0.0, metavar="Z",
                    help="clamp the block at z = Z instead of z = 0: the mesh spans [Z, Lz] and every reported point "
                         "is the whole block's (a particle body whose clamped centres lie above z = 0), m (default 0)")
    ap.add_argument("--output", help="write the JSON here instead of stdout")
    ap.add_argument("--keep", metavar="DIR", help="keep the .inp (and ccx's .dat, .frd, log) in DIR")
    ap.add_argument("--selftest", action="store_true", help="run the closed-form checks (free contraction, "
                    "clamped bar) instead; exits 1 if one fails")
    args = ap.parse_args()
    if not (-1.0 < args.nu < 0.5) or args.E <= 0:
        ap.error("need E > 0 and -1 < nu < 0.5")
    if args.T1 == args.T0:
        ap.error("T1 equals T0: no load")
    if args.sphere_radius <= 0 or args.sphere_radius >= 0.5 * min(args.size):
        ap.error("--sphere-radius must be positive and smaller than half the smallest block size")
    if not (0.0 <= args.clamp_z < 0.5 * args.size[2] - args.sphere_radius):
        ap.error("--clamp-z must lie in [0, Lz/2 - sphere radius): the averaging sphere must stay above the clamp")

    t_start = time.monotonic()
    ccx = ccx_path()
    version = ccx_version(ccx)
    mat = {"E": args.E, "nu": args.nu, "alpha": args.alpha, "T0": args.T0, "T1": args.T1}
    if args.keep:
        args.keep = os.path.abspath(args.keep)
    with tempfile.TemporaryDirectory(prefix="stress_calculix_") as work:
        if args.selftest:
            report, ok = selftest(ccx, work, mat, args.element, args.keep)
            report = {"selftest": report, "ccx_version": version,
                      "wall_time_s": round(time.monotonic() - t_start, 3)}
        else:
            fine_div = tuple(args.divisions)
            coarse_div = tuple(max(1, n // 2) for n in fine_div)
            meshed = (args.size[0], args.size[1], args.size[2] - args.clamp_z)
            sol, wall = solve(ccx, work, "stress_fine", meshed, fine_div, mat, "clamp_bottom", args.element,
                              args.keep)
            fine = block_results(sol, wall, args.sphere_radius, args.clamp_z)
            sol, wall = solve(ccx, work, "stress_coarse", meshed, coarse_div, mat, "clamp_bottom",
                              args.element, args.keep)
            coarse = block_results(sol, wall, args.sphere_radius, args.clamp_z)
            E_a_dT = args.E * args.alpha * (args.T0 - args.T1)

            def change(key, i=None):
                f, c = fine[key], coarse[key]
                if i is not None:
                    f, c = f[i], c[i]
                return 100.0 * (f - c) / f if f != 0 else None

            report = {
                "problem": "block [0,Lx]x[0,Ly]x[Z,Lz], bottom face z=Z (--clamp-z) fully clamped, linear elastic, uniform "
                           "temperature change T0 -> T1 (*EXPANSION ZERO=T0)",
                "solver": f"CalculiX ccx {version}",
                "ccx_version": version,
                "inputs": {"size_m": list(args.size), "E_Pa": args.E, "nu": args.nu, "alpha_per_K": args.alpha,
                           "T0_K": args.T0, "T1_K": args.T1, "divisions": list(fine_div),
                           "coarse_divisions": list(coarse_div), "element": args.element,
                           "sphere_radius_m": args.sphere_radius, "clamp_z_m": args.clamp_z},
                "E_alpha_dT_Pa": E_a_dT,
                "biaxial_film_stress_Pa": E_a_dT / (1.0 - args.nu),
            }
            report.update(fine)
            report["coarse"] = coarse
            report["mesh_change_percent"] = {
                "centre_von_mises": change("centre_von_mises_Pa"),
                "centre_sphere_von_mises": change("centre_sphere_von_mises_Pa"),
                "top_centre_uz": change("top_centre_displacement_m", 2),
                "top_corner_uz": change("top_corner_displacement_m", 2),
            }
            report["wall_time_s"] = round(time.monotonic() - t_start, 3)
            ok = True
    text = json.dumps(report, indent=2) + "\n"
    if args.output:
        with open(args.output, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    if not ok:
        print(f"{PROG}: error: self-test failed", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
