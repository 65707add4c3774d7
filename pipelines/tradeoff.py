#!/usr/bin/python3
"""The trade-off atlas (docs/validation/tradeoff.md): speed against accuracy for every method choice, measured.

  tradeoff.py stability WORK FIGURES   the stability map: build/bin/stability_map, then the figures
  tradeoff.py thermal WORK FIGURES     cost against error of the thermal model on single tracks of the measured
                                       melt pools: particle resolution x method choice, errors against the finest
                                       run and against the measurement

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

BIN = os.environ.get("LPBF_BIN", "build/bin")
GNUPLOT = "pipelines/tradeoff.gp"
MEASURED = "../shared/testdata/meltpool/hofmann-316l-2026.csv"
TRACKS_CONFIG = "data/cases/tracks/tracks.toml"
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
# with the reference model is the reference run.
SPACINGS_UM = (42.0, 31.5, 21.0, 14.0, 10.5, 7.0)
# Method choices, each against the reference model (explicit Euler, enthalpy, Gusarov source, evaporation and
# radiation, every particle integrated). "tracks" is the tracks workflow's setting (active region, 30 µm margin,
# 100 K threshold: data/cases/tracks/tracks.toml).
REFERENCE = ["--active-region=false"]
METHODS = {
    "reference": REFERENCE,
    "tracks": [],
    "active-1K": ["--active-margin", "0m", "--active-threshold", "1K"],
    "active-tight": ["--active-margin", "10um", "--active-threshold", "300K"],
    "implicit-2us": REFERENCE + ["--scheme", "implicit", "--time-step", "2us"],
    "implicit-8us": REFERENCE + ["--scheme", "implicit", "--time-step", "8us"],
    "apparent": REFERENCE + ["--latent", "apparent"],
    "no-evaporation": REFERENCE + ["--evaporation", "off"],
    "surface-source": REFERENCE + ["--source", "surface-gaussian"],
}
# Which methods run at which resolutions: the reference and the tracks setting at every spacing, the rest at the
# workflow's spacing and at twice it; the surface source only on powder (on a bare plate it is the same source).
COARSE_FACTOR = 2.0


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


def write_atomic(path, text):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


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


def ceil_to(x, step):
    return step * math.ceil(x / step - 1e-9)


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
    """One straight track along x on the scene's mid-line, centred in x (docs/GCODE.md: mm, mm/min, W)."""
    p = ROWS[row]
    x0 = 0.5 * (lx - p["track"])
    y = 0.5 * ly
    mm = lambda um: f"{um * 1e-3:.6f}".rstrip("0").rstrip(".")
    dwell_ms = 0.5 * p["track"] * 1e-6 / p["speed"] * 1e3  # as the tracks workflow: half the track's time
    return "\n".join([
        f"; lpbf trade-off atlas: row {row}, one track of {p['track']:g} um (pipelines/tradeoff.py)",
        "G21 G90", f";LAYER:1 Z:{mm(p['powder'])}", f"G0 X{mm(x0)} Y{mm(y)}", f"M3 S{p['power']:g}",
        f"G1 X{mm(x0 + p['track'])} Y{mm(y)} F{p['speed'] * 60000:.10g}", "M5", f"G4 P{dwell_ms:.6g}"]) + "\n"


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
    common = ["--config", TRACKS_CONFIG, "--extent", f"{lx:g}um,{ly:g}um", "--substrate-thickness", f"{sub:g}um",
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
        run([os.path.join(BIN, "lpbf-scan"), b, "--gcode", gc, "--layer", "1", "--config", TRACKS_CONFIG,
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
        plan = []
        if p["powder"] == 0:
            plan += [(s, m) for s in SPACINGS_UM for m in ("reference", "tracks")]
            ref_spacing = min(SPACINGS_UM)
        else:
            ref_spacing = p["spacing"]  # the powder sets the resolution; the substrate's spacing stays
            plan += [(p["spacing"], "reference"), (p["spacing"], "tracks")]
        for s in sorted({p["spacing"], p["spacing"] * COARSE_FACTOR} if p["powder"] == 0 else {p["spacing"]}):
            for m in METHODS:
                if m in ("reference", "tracks") or (m == "surface-source" and p["powder"] == 0):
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
        gnuplot(figure="tradeoff_thermal", csv=sub_path, title=title,
                out=os.path.join(a.figures, f"tradeoff_thermal_{row}.png"), measured=1 if meas else 0,
                front_tmax=fronts["max_temperature_error"], front_width=fronts["width_error"],
                front_measured=fronts["measured_width_error"])
    # The claim the issue asks the charts to show, checked here: a method >= 10x cheaper than the reference with
    # errors below 2 % on the maximum temperature and the width.
    for row in ROWS:
        good = [r for r in results if r["row"] == row and r["cost_ratio"] <= 0.1
                and r["max_temperature_error"] < 0.02 and r["width_error"] < 0.02]
        note(f"{row}: methods >= 10x cheaper than the reference with Tmax and width within 2 %: "
             + (", ".join(r["label"] for r in good) or "none"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, fn in (("stability", cmd_stability), ("thermal", cmd_thermal)):
        s = sub.add_parser(name)
        s.add_argument("work")
        s.add_argument("figures")
        s.set_defaults(fn=fn)
    a = ap.parse_args()
    a.fn(a)


if __name__ == "__main__":
    main()
