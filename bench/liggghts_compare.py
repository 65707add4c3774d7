#!/usr/bin/python3
"""Side-by-side tables of LIGGGHTS and lpbf on liggghts-deposit.in, for docs/benchmarks/deposit/.

usage: liggghts_compare.py LIGGGHTS_OUT LPBF_BENCH_OUT OUTDIR
  LIGGGHTS_OUT:   LIGGGHTS' screen output (thermo lines "step atoms ke cpu")
  LPBF_BENCH_OUT: the directory bench/liggghts_deposit.sh fills when LPBF_BENCH_OUT is set
                  (lpbf.json, lpbf_profile.csv, liggghts_profile.csv)
Writes OUTDIR/liggghts_vs_lpbf_ke.csv (kinetic energy by step, J), OUTDIR/liggghts_vs_lpbf_profile.csv (solid
fraction by height) and OUTDIR/lpbf_bench_report.json (the lpbf report of the run).
"""
import csv
import json
import math
import shutil
import sys


def liggghts_ke(path):
    ke = {}
    thermo = False
    for line in open(path):
        words = line.split()
        if words[:3] == ["Step", "Atoms", "ke"]:
            thermo = True
            continue
        if thermo and len(words) == 4:
            try:
                ke[int(words[0])] = float(words[2])
            except ValueError:
                thermo = False
    return ke


def profile(path):
    rows = list(csv.reader(open(path)))
    return {round(float(r[0]) * 1e6, 2): float(r[1]) for r in rows[1:]}


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    lig_out, bench, out = sys.argv[1:]
    report = json.load(open(f"{bench}/lpbf.json"))
    lig = liggghts_ke(lig_out)
    with open(f"{out}/liggghts_vs_lpbf_ke.csv", "w") as f:
        f.write("step,lpbf_J,liggghts_J\n")
        for step, _, ke in report["dem"]["kinetic_energy_history_step_time_J"]:
            f.write(f"{step},{ke:.5g},{lig.get(step, math.nan):.5g}\n")
    a, b = profile(f"{bench}/lpbf_profile.csv"), profile(f"{bench}/liggghts_profile.csv")
    with open(f"{out}/liggghts_vs_lpbf_profile.csv", "w") as f:
        f.write("z_um,lpbf,liggghts\n")
        for z in sorted(set(a) & set(b)):
            f.write(f"{z:.2f},{a[z]:.4f},{b[z]:.4f}\n")
    shutil.copy(f"{bench}/lpbf.json", f"{out}/lpbf_bench_report.json")


if __name__ == "__main__":
    main()
