#!/usr/bin/python3
"""Summary of a laser-parameter sweep (pipelines/sweep.mk): one row per scan, from the scans' JSON reports.

usage: sweep_summary.py RUN POWER SPEED POINT...   (POINT = P<W>_V<m/s>)
"""
import json
import os
import subprocess
import sys


def main():
    run, power, speed, points = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4:]
    rows = []
    for pt in points:
        p, v = pt.split("_")
        report = json.load(open(os.path.join(run, pt + ".json")))
        rows.append((float(p[1:]), float(v[1:]), report["max_temperature_K"], report["melt_pool_length_m"],
                     report["melt_pool_width_m"], report["melt_pool_depth_m"]))
    rows.sort()
    tmp = os.path.join(run, ".summary.csv.tmp")
    with open(tmp, "w") as f:
        f.write("power_W,speed_m_per_s,max_temperature_K,melt_pool_length_m,melt_pool_width_m,melt_pool_depth_m\n")
        for r in rows:
            f.write("%g,%g,%.6g,%.6g,%.6g,%.6g\n" % r)
    with open(os.path.join(run, "vs_power.csv"), "w") as f:
        f.write("power_W,max_temperature_K\n")
        for r in rows:
            if r[1] == speed:
                f.write("%g,%.6g\n" % (r[0], r[2]))
    with open(os.path.join(run, "vs_speed.csv"), "w") as f:
        f.write("speed_m_per_s,max_temperature_K\n")
        for r in sorted(rows, key=lambda r: r[1]):
            if r[0] == power:
                f.write("%g,%.6g\n" % (r[1], r[2]))
    plots = os.path.relpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "sweep.gp"))  # beside this script
    subprocess.run(["gnuplot", "-e", "run='%s'; power=%g; speed=%g" % (run, power, speed), plots], check=True)
    os.replace(tmp, os.path.join(run, "summary.csv"))
    for r in rows:
        print("sweep: %5.0f W  %4.2f m/s  Tmax %6.0f K" % r[:3])


if __name__ == "__main__":
    main()
