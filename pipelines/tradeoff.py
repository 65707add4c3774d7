#!/usr/bin/python3
"""The trade-off atlas (docs/validation/tradeoff.md): speed against accuracy for every method choice, measured.

  tradeoff.py stability WORK FIGURES   the stability map: build/bin/stability_map, then the figures
  tradeoff.py thermal WORK FIGURES     cost against error of the thermal model on single tracks of the measured
                                       melt pools: particle resolution x method choice, errors against the finest
                                       run and against the measurement
  tradeoff.py deposition WORK FIGURES  the deposited layer against cost: packing, coordination and surface roughness
                                       for the DEM at several softened moduli and steps and the geometric method,
                                       the Yade layer of ../shared/testdata as a reference
  tradeoff.py growth WORK FIGURES PRINT_RUN   cost growth: the scan's time per mm against the bed's size, full and
                                       active region (build/bin/scan_scaling), and each stage's time against the
                                       layer of a print (the reports of PRINT_RUN, the default print)

WORK holds the stage files and tool reports (runs/tradeoff); FIGURES gets each PNG with its CSV beside it
(docs/figures). Every number in the figures comes from a run made by this script; nothing is typed in.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys

# One implementation of each: the tracks workflow's atomic write, rounding and G-code of one track
# (pipelines/tracks.py), and the exact sphere-slab volumes and the stage-file reader of bench/packing.py.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "bench"))
from tracks import ceil_to, gcode as track_gcode, write_atomic  # noqa: E402
from packing import read as read_particles, slab  # noqa: E402

BIN = os.environ.get("LPBF_BIN", "build/bin")
GNUPLOT = "pipelines/tradeoff.gp"
MEASURED = "../shared/testdata/meltpool/hofmann-316l-2026.csv"
CONFIG = "data/cases/tradeoff/tradeoff.toml"
CALIBRATION = "data/cases/tracks/calibration.toml"

# The rows: two prediction rows of the melt-pool validation (never calibration rows), one bare plate and one on
# 30 µm of powder, chosen for their short runs. Scene sizes are those of the tracks workflow (pipelines/tracks.py
# plan) for the row: box, substrate thickness, track length and the spacing the workflow uses.
ROWS = {
    "t451": dict(power=200, speed=1.5, spot=110, powder=0, box=(1375.5, 388.5), substrate=157.5, track=990.0,
                 spacing=10.5),
    "t362": dict(power=150, speed=0.9, spot=110, powder=30, box=(1186.5, 409.5), substrate=157.5, track=780.0,
                 spacing=10.5),
}
# Particle resolution (bare plate): the substrate lattice spacing, from ~1,000 to ~250,000 particles. The finest
# with the reference model is the reference run. 8.75 um sits between the workflow's spacing and the finest, where
# the fast preset's discretisation error crosses 2 %.
SPACINGS_UM = (42.0, 31.5, 21.0, 14.0, 10.5, 8.75, 7.0)
# Method choices, each against the reference model (explicit Euler, enthalpy, Gusarov source, evaporation and
# radiation, every particle integrated: lpbf-scan's defaults and its --fidelity reference). "fast" and "balanced"
# are lpbf-scan's --fidelity presets: the atlas measures them on every run and checks the figures their help states.
METHODS = {
    "reference": ["--fidelity", "reference"],
    "balanced": ["--fidelity", "balanced"],
    "fast": ["--fidelity", "fast"],
    "active-1K": ["--active-region", "--active-margin", "0m", "--active-threshold", "1K"],
    # The far field of issue 12, a multirate one (the active particles whose own bound is 8 steps or more stepped
    # together), on the print's active-region settings with the local bound it needs to tell near from far.
    "far-field-8": ["--active-region", "--active-margin", "0m", "--active-threshold", "1K", "--explicit-bound",
                    "local", "--active-far-steps", "8"],
    "local-bound": ["--explicit-bound", "local"],
    "implicit-2us": ["--scheme", "implicit", "--time-step", "2us"],
    "implicit-8us": ["--scheme", "implicit", "--time-step", "8us"],
    "apparent": ["--latent", "apparent"],
    "no-evaporation": ["--evaporation", "off"],
    "surface-source": ["--source", "surface-gaussian"],
}
# What lpbf-scan --help states for each preset (tools/lpbf-scan.cpp), checked against every row at the workflow's
# resolution: the largest cost ratio to the reference model and the largest errors (Tmax, width, depth, length)
# against it, each with this slack (machine noise on the cost; discretisation on the errors).
PRESET_CLAIMS = {
    "fast": dict(cost=0.14, errors=(0.0005, 0.0005, 0.0015, 0.0135)),
    "balanced": dict(cost=0.58, errors=(0.0, 0.0, 0.0, 0.0)),
}
CLAIM_COST_SLACK = 0.15
CLAIM_ERROR_SLACK = 0.005
# Which methods run at which resolutions: the reference model and the presets at every spacing, the rest at the
# workflow's spacing and at twice it; the surface source only on powder (on a bare plate it is the same source).
COARSE_FACTOR = 2.0
PRESETS = ("reference", "balanced", "fast")


def fail(msg):
    print(f"tradeoff: error: {msg}", file=sys.stderr)
    sys.exit(1)


def note(msg):
    print(f"tradeoff: {msg}", file=sys.stderr, flush=True)


def run(cmd):
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        fail(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr.strip()}")
    return res


def write_csv(path, header, rows):
    lines = [",".join(header)] + [",".join(fmt(r[h]) if h in r else "" for h in header) for r in rows]
    write_atomic(path, "\n".join(lines) + "\n")


def fmt(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def gnuplot(**variables):
    expr = "; ".join(f"{k}='{v}'" if isinstance(v, str) else f"{k}={v}" for k, v in variables.items())
    res = subprocess.run(["gnuplot", "-e", expr, GNUPLOT], capture_output=True, text=True)
    if res.returncode != 0:
        fail(f"gnuplot {GNUPLOT} ({expr}) failed:\n{res.stderr.strip()}")


def calibrated():
    """(absorptivity, melt conductivity factor) of the particle model (calibration.toml [particle_model])."""
    import tomllib
    with open(CALIBRATION, "rb") as f:
        c = tomllib.load(f)["particle_model"]
    return c["absorptivity"], c["melt_conductivity_factor"]


# ---------------------------------------------------------------------------------------------------------------
# stability map

def cmd_stability(a):
    os.makedirs(a.work, exist_ok=True)
    os.makedirs(a.figures, exist_ok=True)
    th, dem = os.path.join(a.figures, "stability_thermal.csv"), os.path.join(a.figures, "stability_dem.csv")
    note("stability map (thermal integrators, DEM step and modulus)")
    run([os.path.join(BIN, "stability_map"), th + ".tmp", dem + ".tmp"])
    os.replace(th + ".tmp", th)
    os.replace(dem + ".tmp", dem)
    gnuplot(figure="stability_thermal", csv=th, out=os.path.join(a.figures, "stability_thermal.png"))
    gnuplot(figure="stability_dem", csv=dem, out=os.path.join(a.figures, "stability_dem.png"))


# ---------------------------------------------------------------------------------------------------------------
# thermal cost against error

def gcode_text(row, lx, ly):
    """One straight track along x on the scene's mid-line, centred in x (the tracks workflow's G-code)."""
    p = ROWS[row]
    x0, y = 0.5 * (lx - p["track"]), 0.5 * ly
    return track_gcode({
        "row_id": row, "power_W": p["power"], "speed_m_s": p["speed"], "laser_diameter_um": p["spot"],
        "spot_definition": "1/e2", "powder_layer_um": p["powder"],
        "scene": {"track_start_um": [x0, y], "track_end_um": [x0 + p["track"], y], "track_length_um": p["track"]}})


def bed(work, row, spacing):
    """The row's bed at this substrate spacing (made once): returns (bed file, gcode file)."""
    p = ROWS[row]
    d = os.path.join(work, row, f"s{spacing:g}")
    os.makedirs(d, exist_ok=True)
    lx, ly = ceil_to(p["box"][0], spacing), ceil_to(p["box"][1], spacing)
    sub = ceil_to(p["substrate"], spacing)
    gc = os.path.join(d, "track.gcode")
    write_atomic(gc, gcode_text(row, lx, ly))
    out = os.path.join(d, "bed.vtkhdf")
    if os.path.exists(out):
        return out, gc
    common = ["--config", CONFIG, "--extent", f"{lx:g}um,{ly:g}um", "--substrate-thickness", f"{sub:g}um",
              "--substrate-spacing", f"{spacing:g}um", "--material", "316L", "--quiet"]
    if p["powder"] == 0:
        run([os.path.join(BIN, "lpbf-deposit"), "--powder", "none", "-o", out + ".tmp.vtkhdf"] + common)
    else:
        dep = os.path.join(d, "deposited.vtkhdf")
        run([os.path.join(BIN, "lpbf-deposit"), "--layer-thickness", f"{p['powder']:g}um", "--seed",
             row[1:], "-o", dep] + common)
        run([os.path.join(BIN, "lpbf-scrape"), dep, "-o", out + ".tmp.vtkhdf", "--quiet"])
        os.remove(dep)
    os.replace(out + ".tmp.vtkhdf", out)
    return out, gc


def scan(work, row, spacing, method, absorptivity, factor):
    """One scan's figures (cached in its report)."""
    p = ROWS[row]
    d = os.path.join(work, row, f"s{spacing:g}")
    report = os.path.join(d, f"{method}.json")
    if not os.path.exists(report):
        b, gc = bed(work, row, spacing)
        out = os.path.join(d, f"{method}.vtkhdf")
        note(f"{row} spacing {spacing:g} um: {method}")
        run([os.path.join(BIN, "lpbf-scan"), b, "--gcode", gc, "--layer", "1", "--config", CONFIG,
             "--spot-diameter", f"{p['spot']:g}um", "--absorptivity", f"{absorptivity:g}",
             "--melt-conductivity-factor", f"{factor:g}", "-o", out, "--report", report + ".tmp", "--quiet"]
            + METHODS[method])
        os.replace(report + ".tmp", report)
        os.remove(out)
    with open(report) as f:
        r = json.load(f)
    mp = r["melt_pool"]  # the track's cross-sections (sub-cell), as the tracks workflow reads them
    return dict(row=row, spacing_um=spacing, method=method, particles=r["particles"],
                wall_time_s=r["wall_time_s"], max_temperature_K=r["max_temperature_K"],
                width_um=1e6 * mp["width_m"], depth_um=1e6 * mp["depth_m"], length_um=1e6 * mp["length_m"],
                energy_error=r["energy_conservation_error"])


def measured_rows():
    if not os.path.exists(MEASURED):
        note(f"{MEASURED} not found: errors against the measurement left out")
        return {}
    with open(MEASURED) as f:
        return {"t" + r["track"]: r for r in csv.DictReader(f) if "t" + r["track"] in ROWS}


def pareto(points, cost, err):
    """Indices of the points no other point beats on both cost and error."""
    front = []
    for i, p in enumerate(points):
        if math.isnan(p[err]):
            continue
        if not any(q[cost] <= p[cost] and q[err] <= p[err] and (q[cost] < p[cost] or q[err] < p[err])
                   for q in points if not math.isnan(q[err])):
            front.append(i)
    return front


def cmd_thermal(a):
    os.makedirs(a.figures, exist_ok=True)
    A, F = calibrated()
    meas = measured_rows()
    results = []
    for row, p in ROWS.items():
        # The presets at every resolution of a bare plate; on powder at the workflow's only (the powder sets the
        # resolution; the substrate's spacing stays). The finest is the reference run's.
        resolutions = SPACINGS_UM if p["powder"] == 0 else (p["spacing"],)
        plan = [(s, m) for s in resolutions for m in PRESETS]
        ref_spacing = min(resolutions)
        for s in sorted({p["spacing"], p["spacing"] * COARSE_FACTOR} if p["powder"] == 0 else {p["spacing"]}):
            for m in METHODS:
                if m in PRESETS or (m == "surface-source" and p["powder"] == 0):
                    continue
                plan.append((s, m))
        rows = [scan(a.work, row, s, m, A, F) for s, m in plan]
        ref = next(r for r in rows if r["method"] == "reference" and r["spacing_um"] == ref_spacing)
        for r in rows:
            r["is_reference"] = int(r is ref)
            r["cost_ratio"] = r["wall_time_s"] / ref["wall_time_s"]
            for q, col in (("max_temperature", "max_temperature_K"), ("width", "width_um"), ("depth", "depth_um"),
                           ("length", "length_um")):
                r[f"{q}_error"] = abs(r[col] / ref[col] - 1)
            m = meas.get(row)
            for q in ("width", "depth"):
                r[f"measured_{q}_error"] = abs(r[f"{q}_um"] / float(m[f"{q}_um"]) - 1) if m else float("nan")
            r["label"] = f"{r['method']} {r['spacing_um']:g}um"
        for err in ("max_temperature_error", "width_error", "measured_width_error"):
            for i in pareto(rows, "wall_time_s", err):
                rows[i][f"pareto_{err}"] = 1
        results += rows
    header = ["row", "spacing_um", "method", "particles", "wall_time_s", "cost_ratio", "max_temperature_K",
              "width_um", "depth_um", "length_um", "energy_error", "max_temperature_error", "width_error",
              "depth_error", "length_error", "measured_width_error", "measured_depth_error", "is_reference",
              "pareto_max_temperature_error", "pareto_width_error", "pareto_measured_width_error", "label"]
    for r in results:
        for h in header:
            r.setdefault(h, 0 if h.startswith("pareto") else float("nan"))
    path = os.path.join(a.figures, "tradeoff_thermal.csv")
    write_csv(path, header, results)
    for row in ROWS:
        sub = [r for r in results if r["row"] == row]
        sub_path = os.path.join(a.figures, f"tradeoff_thermal_{row}.csv")
        write_csv(sub_path, header, sub)
        p = ROWS[row]
        title = (f"{row}: {p['power']} W, {p['speed']} m/s, spot {p['spot']} um, "
                 + ("bare plate" if p["powder"] == 0 else f"{p['powder']} um powder"))
        # The fronts as polylines sorted by cost (plotting input only: the flags are in the CSV beside the figure).
        fronts = {}
        for err in ("max_temperature_error", "width_error", "measured_width_error"):
            pts = sorted((r["wall_time_s"], 100 * r[err]) for r in sub if r[f"pareto_{err}"] == 1)
            fronts[err] = os.path.join(a.work, f"front_{row}_{err}.csv")
            write_atomic(fronts[err], "wall_time_s,error_percent\n" + "".join(f"{w:.6g},{max(e, 0.1):.6g}\n" for w, e in pts))  # 0: the bottom edge
        gnuplot(figure="tradeoff_thermal", csv=sub_path, title=title, methods=" ".join(METHODS),
                out=os.path.join(a.figures, f"tradeoff_thermal_{row}.png"), measured=1 if meas else 0,
                front_tmax=fronts["max_temperature_error"], front_width=fronts["width_error"],
                front_measured=fronts["measured_width_error"])
    # The claim the atlas exists to show, checked here: a method >= 10x cheaper than the reference with errors
    # below 2 % on the maximum temperature and the width (on some row; the atlas fails when none is).
    cheap = []
    for row in ROWS:
        good = [r for r in results if r["row"] == row and r["cost_ratio"] <= 0.1
                and r["max_temperature_error"] < 0.02 and r["width_error"] < 0.02]
        cheap += good
        note(f"{row}: methods >= 10x cheaper than the reference with Tmax and width within 2 %: "
             + (", ".join(f"{r['label']} ({1 / r['cost_ratio']:.1f}x cheaper, Tmax {100 * r['max_temperature_error']:.2f} %, "
                          f"width {100 * r['width_error']:.2f} %)" for r in good) or "none"))
    # The presets' stated figures, against the reference model at the same resolution.
    broken = []
    for row, p in ROWS.items():
        at = [r for r in results if r["row"] == row and r["spacing_um"] == p["spacing"]]
        ref = next(r for r in at if r["method"] == "reference")
        for name, claim in PRESET_CLAIMS.items():
            r = next(r for r in at if r["method"] == name)
            cost = r["wall_time_s"] / ref["wall_time_s"]
            errs = [abs(r[c] / ref[c] - 1) for c in ("max_temperature_K", "width_um", "depth_um", "length_um")]
            note(f"{row}: preset {name}: {cost:.2f}x the reference's time (stated {claim['cost']}), errors "
                 + ", ".join(f"{100 * e:.2f} %" for e in errs))
            if cost > claim["cost"] + CLAIM_COST_SLACK or any(
                    e > c + CLAIM_ERROR_SLACK for e, c in zip(errs, claim["errors"])):
                broken.append(f"{row} {name}")
    if broken:
        fail("the --fidelity presets' stated figures (tools/lpbf-scan.cpp) no longer hold: " + ", ".join(broken))
    if not cheap:
        fail("no method is >= 10x cheaper than the reference with Tmax and width within 2 % on any row")


# ---------------------------------------------------------------------------------------------------------------
# deposition

# The scene: the 15-45 um 316L powder, 0.6 x 0.3 mm periodic, on the bare plane, a 50 um layer deposited with 100 %
# overfill and scraped at 50 um (as the Yade comparison of docs/validation/deposit.md, with the project's powder).
DEPOSIT_SCENE = ["--extent", "0.6mm,0.3mm", "--substrate-thickness", "0", "--layer-thickness", "50um",
                 "--overfill", "1", "--quiet"]
DEM_MODULI_PA = (5e6, 5e7, 5e8)
DEM_DT_FRACTIONS = (0.1, 0.2, 0.3)
GEOMETRIC_SEEDS = (1, 2, 3)
YADE = "../shared/testdata/yade/Layer1_result.txt"  # 1,322 spheres on z = 0, 1 x 0.2 mm, scraped at 30 um
# LIGGGHTS 3.8 on ../shared/bench/liggghts-deposit.in (another scene: 20,000 spheres): bulk packing 0.6288,
# measured by bench/liggghts_deposit.sh (docs/benchmarks/deposit.md); LIGGGHTS is not installed by default.
LIGGGHTS_BULK_PACKING = 0.6288
ROUGHNESS_PIXEL = 2e-6
# What lpbf-deposit --help states for each preset (tools/lpbf-deposit.cpp): the largest CPU time (s; twice the
# measured, for the machine's noise) and the bulk and scraped-layer packing (each within 0.01).
DEPOSIT_PRESET_CLAIMS = {
    "fast": dict(cpu=0.05, bulk=0.605, layer=0.515),
    "balanced": dict(cpu=6.0, bulk=0.617, layer=0.561),
    "reference": dict(cpu=40.0, bulk=0.627, layer=0.560),
}
DEPOSIT_PACKING_SLACK = 0.01


def surface_roughness(x, r, lx, ly):
    """Sq (m): RMS of the top surface height (highest sphere over each 2 um pixel) about its mean."""
    import numpy as np
    nx, ny = int(lx / ROUGHNESS_PIXEL), int(ly / ROUGHNESS_PIXEL)
    top = np.full((nx, ny), np.nan)
    gx = (np.arange(nx) + 0.5) * ROUGHNESS_PIXEL
    gy = (np.arange(ny) + 0.5) * ROUGHNESS_PIXEL
    for (cx, cy, cz), rad in zip(x, r):
        i0, i1 = int((cx - rad) / ROUGHNESS_PIXEL), int((cx + rad) / ROUGHNESS_PIXEL) + 1
        j0, j1 = int((cy - rad) / ROUGHNESS_PIXEL), int((cy + rad) / ROUGHNESS_PIXEL) + 1
        ii = np.arange(i0, i1 + 1)
        jj = np.arange(j0, j1 + 1)
        dx = (ii + 0.5) * ROUGHNESS_PIXEL - cx
        dy = (jj + 0.5) * ROUGHNESS_PIXEL - cy
        h2 = rad * rad - dx[:, None] ** 2 - dy[None, :] ** 2
        z = np.where(h2 >= 0, cz + np.sqrt(np.maximum(h2, 0)), np.nan)
        iw, jw = ii % nx, jj % ny  # periodic
        block = top[np.ix_(iw, jw)]
        top[np.ix_(iw, jw)] = np.fmax(block, z)
    t = top[np.isfinite(top)]
    return float(np.sqrt(np.mean((t - t.mean()) ** 2))), float(np.isfinite(top).mean())


def read_bed(path):
    """The powder particles (state 0) of a stage file: centres and radii (m)."""
    x, r, st, _ = read_particles(path)
    keep = st == 0
    return x[keep], r[keep]


def cmd_deposition(a):
    os.makedirs(a.figures, exist_ok=True)
    d = os.path.join(a.work, "deposition")
    os.makedirs(d, exist_ok=True)
    runs = [("geometric", f"seed {s}", ["--method", "geometric", "--seed", str(s)]) for s in GEOMETRIC_SEEDS]
    runs += [("dem", f"E {E:g} Pa; dt {f:g} dt_R", ["--method", "dem", "--youngs-modulus", f"{E:g}Pa",
                                                    "--dt-fraction", f"{f:g}", "--seed", "1", "--force"])
             for E in DEM_MODULI_PA for f in DEM_DT_FRACTIONS]
    # lpbf-deposit's --fidelity presets, run as a user runs them, against what their help states.
    runs += [(f"preset-{name}", name, ["--fidelity", name, "--seed", "1"]) for name in DEPOSIT_PRESET_CLAIMS]
    rows = []
    for method, label, args in runs:
        tag = label.replace(" ", "").replace(";", "_")
        dep, scr = os.path.join(d, f"{method}_{tag}.vtkhdf"), os.path.join(d, f"{method}_{tag}.scraped.vtkhdf")
        dep_rep, scr_rep = dep.replace(".vtkhdf", ".json"), scr.replace(".vtkhdf", ".json")
        if not os.path.exists(scr_rep):
            note(f"deposition: {method} {label}")
            run([os.path.join(BIN, "lpbf-deposit"), "-o", dep, "--report", dep_rep] + DEPOSIT_SCENE + args)
            run([os.path.join(BIN, "lpbf-scrape"), dep, "-o", scr, "--report", scr_rep + ".tmp", "--quiet"])
            os.replace(scr_rep + ".tmp", scr_rep)
        with open(dep_rep) as f:
            dj = json.load(f)
        with open(scr_rep) as f:
            sj = json.load(f)
        x, r = read_bed(scr)
        sq, cover = surface_roughness(x, r, 0.6e-3, 0.3e-3)
        E = next((float(args[i + 1][:-2]) for i, v in enumerate(args) if v == "--youngs-modulus"), float("nan"))
        fr = next((float(args[i + 1]) for i, v in enumerate(args) if v == "--dt-fraction"), float("nan"))
        rows.append(dict(method=method, label=label, youngs_modulus_Pa=E, dt_fraction=fr,
                         cpu_time_s=dj["deposition_cpu_time_s"], particles=dj["deposited"],
                         bulk_packing=dj["packing_fraction_bulk"], layer_packing=sj["packing_fraction_layer"],
                         coordination=sj["coordination_number"], roughness_um=1e6 * sq,
                         max_overlap=dj["max_overlap_over_diameter"]))
    refs = []
    if os.path.exists(YADE):
        import numpy as np
        arr = np.loadtxt(YADE, comments="#")
        yx, yr = arr[:, 1:4] * 1e-6, arr[:, 4] * 1e-6
        keep = yx[:, 2] <= 30e-6  # the scraped layer (centres below the 30 um blade)
        yx, yr = yx[keep], yr[keep]
        lx, ly = 1e-3, 0.2e-3
        band = sum(slab(z, rr, 0.0, 30e-6) for (_, _, z), rr in zip(yx, yr)) / (lx * ly * 30e-6)
        sq, _ = surface_roughness(yx, yr, lx, ly)
        refs.append(dict(reference="yade", layer_packing=band, roughness_um=1e6 * sq))
    else:
        note(f"{YADE} not found: the Yade reference left out")
    path = os.path.join(a.figures, "tradeoff_deposition.csv")
    write_csv(path, ["method", "label", "youngs_modulus_Pa", "dt_fraction", "particles", "cpu_time_s",
                     "bulk_packing", "layer_packing", "coordination", "roughness_um", "max_overlap"], rows)
    ref_path = os.path.join(a.work, "deposition_references.csv")
    write_atomic(ref_path, "reference,layer_packing,roughness_um\n" + "".join(
        f"{r['reference']},{r['layer_packing']:.6g},{r['roughness_um']:.6g}\n" for r in refs))
    yade = refs[0] if refs else dict(layer_packing=float("nan"), roughness_um=float("nan"))
    gnuplot(figure="deposition", csv=path, out=os.path.join(a.figures, "tradeoff_deposition.png"),
            yade_packing=yade["layer_packing"], yade_roughness=yade["roughness_um"],
            liggghts_packing=LIGGGHTS_BULK_PACKING)
    for r in rows:
        note(f"deposition {r['method']} {r['label']}: {r['cpu_time_s']:.2f} s, bulk {r['bulk_packing']:.3f}, "
             f"layer {r['layer_packing']:.3f}, coordination {r['coordination']:.2f}, Sq {r['roughness_um']:.2f} um")
    if refs:
        note(f"Yade layer: band packing {yade['layer_packing']:.3f}, Sq {yade['roughness_um']:.2f} um")
    broken = []
    for name, claim in DEPOSIT_PRESET_CLAIMS.items():
        r = next(r for r in rows if r["method"] == f"preset-{name}")
        if (r["cpu_time_s"] > claim["cpu"] or abs(r["bulk_packing"] - claim["bulk"]) > DEPOSIT_PACKING_SLACK
                or abs(r["layer_packing"] - claim["layer"]) > DEPOSIT_PACKING_SLACK):
            broken.append(name)
    if broken:
        fail("lpbf-deposit's --fidelity presets' stated figures (tools/lpbf-deposit.cpp) no longer hold: "
             + ", ".join(broken))


# ---------------------------------------------------------------------------------------------------------------
# cost growth

def loglog_slope(xs, ys):
    lx, ly = [math.log(x) for x in xs], [math.log(y) for y in ys]
    n = len(lx)
    mx, my = sum(lx) / n, sum(ly) / n
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sum((a - mx) ** 2 for a in lx)


GROWTH_SCALES = ("1", "2", "4", "8")  # beds of 0.6 s x 0.3 s mm: 4,146 to 268,706 particles


def cmd_growth(a):
    os.makedirs(a.work, exist_ok=True)
    os.makedirs(a.figures, exist_ok=True)
    note("cost growth with the bed's size (scan_scaling: full and active region)")
    res = run([os.path.join(BIN, "scan_scaling"), "--threshold", "1", *GROWTH_SCALES])
    lines = [l for l in res.stdout.splitlines() if l and not l.startswith("#")]
    rows = list(csv.DictReader(lines))
    bed = []
    for r in rows:
        bed.append(dict(particles=int(r["particles"]), full_s_per_mm=float(r["full_s_per_mm"]),
                        active_s_per_mm=float(r["active_s_per_mm"]), mean_active=float(r["mean_active"]),
                        dTmax=float(r["dTmax"])))
    n = [b["particles"] for b in bed]
    slope_full = loglog_slope(n, [b["full_s_per_mm"] for b in bed])
    big = [b for b in bed if b["particles"] >= 60000]  # beds larger than the heated region
    slope_active = loglog_slope([b["particles"] for b in big], [b["active_s_per_mm"] for b in big]) \
        if len(big) > 1 else float("nan")
    bed_csv = os.path.join(a.figures, "growth_bed.csv")
    write_csv(bed_csv, ["particles", "full_s_per_mm", "active_s_per_mm", "mean_active", "dTmax"], bed)
    # Layers of the print: each stage's wall time and the particles it read.
    layers = []
    k = 1
    while os.path.exists(os.path.join(a.print_run, f"L{k}.scanned.json")):
        rec = dict(layer=k)
        for stage, name in (("scan", "scanned"), ("cool", "cooled"), ("stress", "stressed")):
            path = os.path.join(a.print_run, f"L{k}.{name}.json")
            if os.path.exists(path):
                with open(path) as f:
                    j = json.load(f)
                rec[f"{stage}_s"] = j.get("wall_time_s", float("nan"))
                if stage == "scan":
                    rec["particles"] = j.get("particles", float("nan"))
        layers.append(rec)
        k += 1
    if not layers:
        fail(f"{a.print_run}: no L1.scanned.json (run the print first: make -f Makefile.workflow)")
    header = ["layer", "particles", "scan_s", "cool_s", "stress_s"]
    for r in layers:
        for h in header:
            r.setdefault(h, float("nan"))
    layer_csv = os.path.join(a.figures, "growth_layers.csv")
    write_csv(layer_csv, header, layers)
    slopes = {}
    for stage in ("scan", "cool", "stress"):
        pts = [(r["layer"], r[f"{stage}_s"]) for r in layers if not math.isnan(r[f"{stage}_s"])]
        slopes[stage] = loglog_slope(*zip(*pts)) if len(pts) > 1 else float("nan")
    note(f"bed size: log-log slope of the scan's time per mm: full {slope_full:.2f}, active {slope_active:.2f} "
         f"(beds >= 60,000 particles); layers: scan {slopes['scan']:.2f}, cool {slopes['cool']:.2f}, "
         f"stress {slopes['stress']:.2f}")
    gnuplot(figure="growth", bed_csv=bed_csv, layer_csv=layer_csv, out=os.path.join(a.figures, "growth.png"),
            slope_full=slope_full, slope_active=slope_active, slope_scan=slopes["scan"], slope_cool=slopes["cool"],
            slope_stress=slopes["stress"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, fn in (("stability", cmd_stability), ("thermal", cmd_thermal), ("deposition", cmd_deposition),
                     ("growth", cmd_growth)):
        s = sub.add_parser(name)
        s.add_argument("work")
        s.add_argument("figures")
        if name == "growth":
            s.add_argument("print_run")
        s.set_defaults(fn=fn)
    a = ap.parse_args()
    a.fn(a)


if __name__ == "__main__":
    main()
