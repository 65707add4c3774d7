#!/bin/bash
# The print's stress analysis alone: lpbf-stress after each layer's cooling (carrying the state forward), then the
# part at 293 K released from the plate, on the cooled layers of a finished print (default runs/print, made by
# `make -f Makefile.workflow`). Prints per stage the wall time, peak resident memory, solver steps and the part's
# mean von Mises stress; the total at the end. The calibration is redone (a private cache), as on a fresh machine.
# usage: bench/stress_chain.sh [RUN=runs/print]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${LPBF_BIN:-$root/build/bin}
run=${1:-$root/runs/print}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
layers=$(ls "$run"/L*.cooled.vtkhdf 2>/dev/null | wc -l)
if ((layers == 0)); then
  echo "stress_chain: no L<k>.cooled.vtkhdf in $run (run make -f Makefile.workflow first)" >&2
  exit 1
fi
stage() {  # name, then lpbf-stress's arguments
  local name=$1
  shift
  /usr/bin/time -f "%e %U %S %M" -o "$work/$name.time" "$bin/lpbf-stress" "$@" -o "$work/$name.vtkhdf" \
    --report "$work/$name.json" --cache-dir "$work/cache" --quiet
  /usr/bin/python3 - "$work/$name.json" "$work/$name.time" "$name" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); wall, user, sys_, rss = open(sys.argv[2]).read().split()[-4:]
s = r["solver"]
print(f"{sys.argv[3]:>5}: {float(wall):6.1f} s wall, {float(user) + float(sys_):6.1f} s CPU, {int(rss) / 1e6:.2f} GB, {r['body_particles']:6d} particles, "
      f"{s['iterations']:4d} steps ({s['preconditioner']}), calibrated here {r['calibrated_here']}, "
      f"mean von Mises {r['mean_von_mises_Pa'] / 1e6:.2f} MPa")
PY
}
start=$(date +%s.%N)
prev=()
for k in $(seq 1 "$layers"); do
  stage "L$k" "$run/L$k.cooled.vtkhdf" "${prev[@]}"
  prev=(--previous "$work/L$k.vtkhdf")
done
stage part "$run/L$layers.cooled.vtkhdf" "${prev[@]}" --temperature 293K --release
echo "total: $(echo "$(date +%s.%N) - $start" | bc) s for $((layers + 1)) stress stages"
uptime
