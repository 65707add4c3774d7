#!/bin/bash
# The default print, timed end to end, beside the same print on the code path before the performance options of
# 2026-12-24 (issue 12): the multirate far field (active-far-steps, active-far-tiers), the active region's rebuild interval
# (active-rebuild-steps), the coolings' temperature tolerances (solve-temperature-error, iteration-tolerance), the
# coolings' threads (threads) and the stress equilibrium's tolerance ([stress] tolerance) taken out of data/cases/print/print.toml, so every one of
# them is back at its default, and the coolings' max-step-change back at 200 K, one stage at a time as the print
# ran then. "now" runs as `make -f Makefile.workflow` runs the print: two stages at a time (PRINT_JOBS, default 2;
# a layer's stress beside the next layer's stages). Both run with the tools already built, one after the other,
# into runs/bench-print/{now,before}; prints each one's wall time, its stages' sums (scan, cool, stress) and its
# answers (consolidated fraction, central peaks, mean von Mises), then the ratio.
# usage: bench/print.sh [BUILD=build]   (PRINT_JOBS=1 bench/print.sh: "now" one stage at a time too)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-build}
out=$root/runs/bench-print
mkdir -p "$out"
cd "$root"
make -s -f Makefile.workflow build BUILD="$build" >/dev/null
before_config=$out/print-before.toml
# The five lines go, with their continuation comments, max-step-change is set back to 200 K; the rest of the file
# is kept as it is.
/usr/bin/python3 - data/cases/print/print.toml "$before_config" <<'PY'
import re, sys
src, dst = sys.argv[1], sys.argv[2]
drop = ("active-far-steps", "active-far-tiers", "active-rebuild-steps", "solve-temperature-error", "iteration-tolerance", "tolerance",
        "threads")
out, dropping = [], False
for line in open(src):
    if re.match(r"^max-step-change\s*=", line):
        out.append('max-step-change = "200K"\n')
        dropping = True
        continue
    if re.match(r"^(%s)\s*=" % "|".join(drop), line):
        dropping = True
        continue
    if dropping and re.match(r"^\s+#", line):
        continue
    dropping = False
    out.append(line)
open(dst, "w").write("".join(out))
PY
for key in active-far-steps active-far-tiers active-rebuild-steps solve-temperature-error iteration-tolerance tolerance threads; do
  if grep -q "^$key" "$before_config"; then
    echo "bench/print.sh: $key is still in $before_config" >&2
    exit 1
  fi
done
run() {  # name, config, jobs
  rm -rf "$out/$1"
  local t0
  t0=$(date +%s.%N)
  make -s -j"$3" -f Makefile.workflow print-run BUILD="$build" PRINT_CONFIG="$2" PRINT_RUN="$out/$1" PRINT_PROGRESS=no
  echo "$(date +%s.%N) - $t0" | bc >"$out/$1.wall"
}
run before "$before_config" 1
run now data/cases/print/print.toml "${PRINT_JOBS:-2}"
/usr/bin/python3 - "$out" <<'PY'
import glob, json, os, sys
out = sys.argv[1]
def summary(name):
    d = os.path.join(out, name)
    r = json.load(open(os.path.join(d, "report.json")))
    part = lambda pattern: sum(json.load(open(f))["wall_time_s"] for f in glob.glob(os.path.join(d, pattern)))
    wall = float(open(os.path.join(out, name + ".wall")).read())
    return dict(wall=wall, stages=r["wall_time_s"], scan=part("L*.scanned.json"), cool=part("L*.cooled.json"),
                stress=part("*.stressed.json"), fraction=r["consolidated_fraction"],
                peaks=r["central_point_peaks_K"], vm=r["mean_von_mises_Pa"])
b, n = summary("before"), summary("now")
for name, s in (("before", b), ("now", n)):
    print(f"{name:>6}: {s['wall']:6.1f} s wall (stages {s['stages']:.1f} s: scans {s['scan']:.1f}, coolings "
          f"{s['cool']:.1f}, stress {s['stress']:.1f}); consolidated {s['fraction']:.6f}, mean von Mises "
          f"{s['vm'] / 1e6:.2f} MPa")
worst = max(abs(x / y - 1) for x, y in zip(n["peaks"], b["peaks"]))
print(f" ratio: {b['wall'] / n['wall']:.2f}x faster; consolidated fraction {n['fraction'] - b['fraction']:+.2e}, "
      f"central peaks within {100 * worst:.3f} %, mean von Mises {100 * (n['vm'] / b['vm'] - 1):+.3f} %")
PY
uptime
