#!/bin/bash
# Side by side: LIGGGHTS 3.8 and lpbf-deposit --method dem on the scene of ../shared/bench/liggghts-deposit.in
# (20,000 316L spheres 16/24/32/40 um at 15/35/35/15 % by mass, 7950 kg/m3, Hertz with tangential history,
# E = 5e7 Pa, nu = 0.3, e = 0.5, mu = 0.5, no rolling friction, dt = 1e-7 s, 150,000 steps, 1 x 1 mm periodic in
# x and y, plane wall at z = 0, cloud inserted in 0.05..1.45 mm at -0.2 m/s, neighbour skin 5 um), one thread each.
# Prints both wall times, their ratio and both bulk packing fractions (0.05..0.20 mm) and coordinations, measured
# by bench/packing.py the same way for both outputs; lpbf runs once per LPBF_SLEEP_SPEEDS entry (default "0
# 3e-4m/s": without and with sleeping particles).
#
# usage: bench/liggghts_deposit.sh [--reuse-liggghts DIR] [N] [STEPS]
#   --reuse-liggghts DIR: take LIGGGHTS' final.dump and walltime.txt ("start end" epoch seconds) from DIR
#   instead of running it again (a 150,000-step run takes 7-11 minutes here).
# LPBF_BENCH_OUT=DIR keeps both beds' packing profiles, lpbf's report and (when LIGGGHTS ran) LIGGGHTS' run in DIR;
# bench/liggghts_compare.py turns them into the tables of docs/benchmarks/deposit/.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
reuse=""
if [ "${1:-}" = "--reuse-liggghts" ]; then reuse=$2; shift 2; fi
N=${1:-20000}
STEPS=${2:-150000}
bin=${LPBF_BIN:-$root/build/bin}
deck=${LIGGGHTS_DECK:-$root/../shared/bench/liggghts-deposit.in}
[ -f "$deck" ] || deck=/work/shared/bench/liggghts-deposit.in
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

if [ -n "$reuse" ]; then
  lig_dump=$reuse/final.dump
  read -r t0 t1 < "$reuse/walltime.txt"
else
  (cd "$work" && cp "$deck" in.deck && t0=$(date +%s.%N) &&
   liggghts -in in.deck -var N "$N" -var STEPS "$STEPS" -log none > liggghts.out 2>&1 &&
   t1=$(date +%s.%N) && echo "$t0 $t1" > walltime.txt)
  lig_dump=$work/final.dump
  read -r t0 t1 < "$work/walltime.txt"
fi
lig_time=$(echo "$t1 - $t0" | bc -l)

# lpbf once per sleep speed (LPBF_SLEEP_SPEEDS, "0" = every particle integrated every step, the default of the
# tool; docs/benchmarks/deposit.md): each run's wall time against LIGGGHTS', its packing and coordination.
lig_phi=$(/usr/bin/python3 "$here/packing.py" "$lig_dump" 0.05e-3 0.20e-3 --area 1e-3,1e-3 --coordination 1e-3)
printf 'N %s steps %s\n' "$N" "$STEPS"
printf 'LIGGGHTS wall time %.1f s, bulk %s\n' "$lig_time" "$lig_phi"
lig_packing=$(echo "$lig_phi" | awk '{print $4}')
for sleep in ${LPBF_SLEEP_SPEEDS:-0 3e-4m/s}; do
  tag=$(echo "$sleep" | tr -c 'a-zA-Z0-9.-' '_')
  s0=$(date +%s.%N)
  "$bin/lpbf-deposit" -o "$work/lpbf.vtkhdf" --method dem --psd "$root/data/powders/316L-liggghts-4.csv" \
    --extent 1mm,1mm --substrate-thickness 0 --count "$N" --density 7950kg/m^3 \
    --youngs-modulus 5e7Pa --poisson-ratio 0.3 --restitution 0.5 --friction 0.5 --rolling-friction 0 \
    --dt 1e-7s --steps "$STEPS" --insert-gap 0.05mm --insert-height 1.4mm --insert-velocity 0.2m/s --skin 5um \
    --bulk-band 0.05mm,0.2mm --history-every 5000 --seed 1 --sleep-speed "$sleep" --report "$work/lpbf.json" -q
  s1=$(date +%s.%N)
  lpbf_time=$(echo "$s1 - $s0" | bc -l)
  lpbf_cpu=$(/usr/bin/python3 -c "import json; print(json.load(open('$work/lpbf.json'))['deposition_cpu_time_s'])")
  cp "$work/lpbf.json" "${LPBF_BENCH_REPORT:-/dev/null}" 2>/dev/null || true
  if [ -n "${LPBF_BENCH_OUT:-}" ]; then  # keep both beds' packing profiles (2 um slices) and the lpbf report
    mkdir -p "$LPBF_BENCH_OUT"
    if [ "$sleep" = 0 ]; then suffix=""; else suffix="_sleep_$tag"; fi
    cp "$work/lpbf.json" "$LPBF_BENCH_OUT/lpbf$suffix.json"
    if [ -z "$reuse" ] && [ ! -d "$LPBF_BENCH_OUT/liggghts-run" ]; then  # LIGGGHTS' run, reusable with --reuse-liggghts
      mkdir -p "$LPBF_BENCH_OUT/liggghts-run"
      cp "$work/final.dump" "$work/walltime.txt" "$work/liggghts.out" "$LPBF_BENCH_OUT/liggghts-run/"
      /usr/bin/python3 "$here/packing.py" "$lig_dump" 0 0.3e-3 --area 1e-3,1e-3 --profile 2e-6 > "$LPBF_BENCH_OUT/liggghts_profile.csv"
    fi
    /usr/bin/python3 "$here/packing.py" "$work/lpbf.vtkhdf" 0 0.3e-3 --area 1e-3,1e-3 --profile 2e-6 > "$LPBF_BENCH_OUT/lpbf${suffix}_profile.csv"
  fi
  lpbf_phi=$(/usr/bin/python3 "$here/packing.py" "$work/lpbf.vtkhdf" 0.05e-3 0.20e-3 --area 1e-3,1e-3 --coordination 1e-3)
  lpbf_packing=$(echo "$lpbf_phi" | awk '{print $4}')
  bytes=$(/usr/bin/python3 -c "import json; print(round(json.load(open('$work/lpbf.json'))['dem']['state_bytes_per_particle']))")
  printf 'lpbf --sleep-speed %s: wall time %.1f s (CPU %.1f s), bulk %s, DEM state %s B/particle\n' "$sleep" \
    "$lpbf_time" "$lpbf_cpu" "$lpbf_phi" "$bytes"
  printf '  speed-up (LIGGGHTS / lpbf) %.2f by wall time, %.2f by lpbf CPU time; packing difference %+.4f\n' \
    "$(echo "$lig_time / $lpbf_time" | bc -l)" "$(echo "$lig_time / $lpbf_cpu" | bc -l)" \
    "$(echo "$lpbf_packing - $lig_packing" | bc -l)"
done
uptime
