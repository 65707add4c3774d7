#!/usr/bin/python3
"""The stress stage's validation report (pipelines/stress.mk): reads RUN/metrics.json, written by the
StressValidation tests, and writes RUN/report.json (each metric with its target and whether it is met), the CSV data
and the figure of the tensile plateau (gnuplot).

usage: stress_validation_report.py RUN
"""
import json
import os
import subprocess
import sys

TARGETS = {  # metric: (target, tolerance, what)
    "clamped_bar_sigma_ratio": (1.0, 0.05, "bar clamped at both ends, cooled 100 K: sigma / (E alpha dT)"),
    "free_bar_strain_ratio": (1.0, 0.01, "free bar cooled 100 K: strain / (alpha dT)"),
    "free_bar_max_stress_ratio": (0.0, 0.01, "free bar: largest von Mises / (E alpha dT)"),
    "tensile_E_ratio": (1.0, 0.03, "tensile test on a new packing: E / E_material"),
    "tensile_nu_error": (0.0, 0.03, "tensile test on a new packing: nu - nu_material"),
    "tensile_anisotropy": (1.0, 0.05, "tensile tests on a new packing: E_z / mean(E_x, E_y)"),
    "bilayer_curvature_ratio": (1.0, 0.05, "bilayer, mismatch strain 1e-3: curvature / Timoshenko 3 de / (2 h)"),
    "yield_plateau_ratio": (1.0, 0.03, "tensile plateau on a new packing / yield stress"),
}


def main():
    run = sys.argv[1]
    with open(os.path.join(run, "metrics.json")) as f:
        m = json.load(f)
    report = {"metrics": {}, "details": {}}
    for key, (target, tol, what) in TARGETS.items():
        if key not in m:
            report["metrics"][key] = {"value": None, "what": what, "met": False}
            continue
        v = m[key]
        report[key] = v
        report["metrics"][key] = {"value": v, "target": target, "tolerance": tol, "what": what,
                                  "met": abs(v - target) <= tol}
    if "calculix_ratio" in m:
        c = m["calculix_ratio"]
        report["calculix_ratio"] = c
        for part in ("centre_von_mises", "top_centre_uz"):
            report["metrics"]["calculix_ratio." + part] = {
                "value": c[part], "target": 1.0, "tolerance": 0.10, "met": abs(c[part] - 1.0) <= 0.10,
                "what": "clamped block 0.6 x 0.6 x 0.3 mm cooled 100 K, lpbf / CalculiX (C3D20R) clamped at the "
                        "plane of the clamped particles' springs (clamp_z_m)"}
    else:
        report["calculix_ratio"] = None
        report["metrics"]["calculix_ratio"] = {"value": None, "met": False,
                                               "what": "CalculiX not installed (calculix-ccx)"}
    for key in ("tensile", "clamped_bar", "bilayer", "calculix_block_lpbf", "calculix_reference"):
        if key in m:
            report["details"][key] = m[key]
    report["all_met"] = all(v.get("met") for v in report["metrics"].values())
    if "yield_curve" in m:
        with open(os.path.join(run, "tensile_plateau.csv"), "w") as f:
            f.write("strain,stress_Pa\n")
            for e, s in m["yield_curve"]:
                f.write("%.9g,%.9g\n" % (e, s))
        sy = m.get("yield_stress_Pa", 276e6)
        subprocess.run(["gnuplot", "-e",
                        "set terminal pngcairo size 800,520; set output '%s/tensile_plateau.png';"
                        "set datafile separator ','; set key bottom right; set grid;"
                        "set xlabel 'strain'; set ylabel 'stress (MPa)';"
                        "set title 'Tensile test with perfectly plastic springs (packing not used in the calibration)';"
                        "plot '%s/tensile_plateau.csv' skip 1 using 1:($2/1e6) with linespoints title 'lpbf', "
                        "%g title 'yield stress 293 K' dashtype 2" % (run, run, sy / 1e6)], check=True)
        report["figures"] = ["tensile_plateau.png"]
    tmp = os.path.join(run, ".report.json.tmp")
    with open(tmp, "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    os.replace(tmp, os.path.join(run, "report.json"))
    for key, v in report["metrics"].items():
        print("%-36s %-12s %s" % (key, "%.4f" % v["value"] if v.get("value") is not None else "-",
                                   "ok" if v.get("met") else "MISSED"))


if __name__ == "__main__":
    main()
