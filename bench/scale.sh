#!/bin/sh
# Scale (issue 14): the stages' wall time and peak memory as the input grows by 10x steps, to show there is no
# super-linear blow-up. Two series:
#   meshes: spheres of ~10k, ~100k and ~1M triangles through lpbf-slice (0.1 mm layers, 0.1 mm hatch)
#   beds:   fresh beds of ~10k, ~100k and ~1M particles (1.0, 3.3 and 10.3 mm square: 100 µm of substrate
#           lattice + one 50 µm layer of the 15-45 µm 316L powder) through lpbf-deposit, lpbf-scrape,
#           lpbf-scan (one 1 mm track, 200 W, 1 m/s, --fidelity fast: the active region), lpbf-cool (to 473 K)
#           lpbf-extract, lpbf-stress (the track's bonded particles and the plate under them) and lpbf-info
# Writes build/bench/scale/scale.csv (series, size, stage, wall_s, max_rss_kB) and prints it with the log-log
# slope of each stage's time and memory against size. Usage, from the checkout:
#   bench/scale.sh [build-dir] [largest: 1 = up to 1M (default), 0 = up to 100k]
set -eu
build=${1:-build}
largest=${2:-1}
bin="$build/bin"
out="$build/bench/scale"
mkdir -p "$out"
csv="$out/scale.csv"
echo "series,size,stage,wall_s,max_rss_kB" >"$csv"

# Runs a stage under /usr/bin/time and appends its row.
measure() {  # series size stage command...
  series=$1 size=$2 stage=$3
  shift 3
  /usr/bin/time -f "%e %M" -o "$out/time.txt" "$@" --quiet >/dev/null
  read -r wall rss <"$out/time.txt"
  echo "$series,$size,$stage,$wall,$rss" | tee -a "$csv"
}

# --- meshes: the slice benchmark's sphere generator (bench/slice_bench.cpp)
nice cmake --build "$build" -j1 --target lpbf lpbf-slice lpbf-deposit lpbf-scrape lpbf-scan lpbf-cool lpbf-extract lpbf-stress lpbf-info >/dev/null
c++ -std=c++20 -O2 -DNDEBUG -Ilib -I"$build/generated" -isystem /usr/include/eigen3 bench/slice_bench.cpp \
  "$build/lib/liblpbf.a" -lpolyclipping -lgmp -lmpfr -lpthread -o "$out/slice_bench"
sizes="10000 100000"
[ "$largest" = 1 ] && sizes="$sizes 1000000"
for n in $sizes; do
  "$out/slice_bench" "$n" "$out/sphere-$n.stl" >/dev/null
  measure mesh "$n" slice "$bin/lpbf-slice" "$out/sphere-$n.stl" -o "$out/sphere-$n.gcode" --layer-thickness 0.1mm \
    --hatch-spacing 0.1mm
done

# --- beds
extents="1.0 3.3"
[ "$largest" = 1 ] && extents="$extents 10.3"
for e in $extents; do
  d="$out/bed-$e"
  mkdir -p "$d"
  measure bed "$e" deposit "$bin/lpbf-deposit" -o "$d/dep.vtkhdf" --extent "${e}mm,${e}mm" --layer-thickness 50um \
    --substrate-thickness 100um
  n=$("$bin/lpbf-info" "$d/dep.vtkhdf" --json | /usr/bin/python3 -c "import json,sys; print(json.load(sys.stdin)['particles'])")
  measure bed "$n" scrape "$bin/lpbf-scrape" "$d/dep.vtkhdf" -o "$d/scr.vtkhdf"
  # one 1 mm track through the middle of the bed
  c=$(/usr/bin/python3 -c "print($e / 2)")
  x0=$(/usr/bin/python3 -c "print($e / 2 - 0.5)")
  x1=$(/usr/bin/python3 -c "print($e / 2 + 0.5)")
  printf 'G21 G90\n;LAYER:1 Z:0.05\nG0 X%s Y%s\nM3 S200\nG1 X%s Y%s F60000\nM5\n' "$x0" "$c" "$x1" "$c" >"$d/track.gcode"
  measure bed "$n" scan "$bin/lpbf-scan" "$d/scr.vtkhdf" --gcode "$d/track.gcode" --layer 1 --spot-diameter 80um \
    --fidelity fast --bc=-z=fixed:303K -o "$d/scan.vtkhdf"
  measure bed "$n" cool "$bin/lpbf-cool" "$d/scan.vtkhdf" --target 473K --bc=-z=fixed:303K -o "$d/cool.vtkhdf"
  measure bed "$n" extract "$bin/lpbf-extract" "$d/cool.vtkhdf" -o "$d/part.vtkhdf"
  # the first run calibrates the spring model (cached in ~/.cache/lpbf): measured from the second run on
  [ -f "$out/calibrated" ] || { "$bin/lpbf-stress" "$d/cool.vtkhdf" -o "$d/stress.vtkhdf" -q && touch "$out/calibrated"; }
  measure bed "$n" stress "$bin/lpbf-stress" "$d/cool.vtkhdf" -o "$d/stress.vtkhdf"
  measure bed "$n" info "$bin/lpbf-info" "$d/cool.vtkhdf"
  # the deposit row carries the extent as its size: relabel it with the particle count
  sed -i "s/^bed,$e,deposit,/bed,$n,deposit,/" "$csv"
done

# --- log-log slopes between the smallest and the largest size of each series and stage
/usr/bin/python3 - "$csv" <<'EOF'
import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
groups = {}
for r in rows:
    groups.setdefault((r["series"], r["stage"]), []).append(r)
print("series stage: log-log slope of wall time, of peak memory (1 = linear)")
for (series, stage), rs in groups.items():
    rs.sort(key=lambda r: float(r["size"]))
    a, b = rs[0], rs[-1]
    ls = math.log(float(b["size"]) / float(a["size"]))
    if ls <= 0:
        continue
    tw = math.log(max(float(b["wall_s"]), 0.01) / max(float(a["wall_s"]), 0.01)) / ls
    tm = math.log(float(b["max_rss_kB"]) / float(a["max_rss_kB"])) / ls
    print(f"{series} {stage}: {tw:.2f}, {tm:.2f}  ({a['size']} -> {b['size']}: {a['wall_s']} -> {b['wall_s']} s, "
          f"{int(a['max_rss_kB'])//1024} -> {int(b['max_rss_kB'])//1024} MB)")
EOF
