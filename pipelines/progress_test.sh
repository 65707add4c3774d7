#!/bin/sh
# Test of pipelines/progress.sh: the stage count, the elapsed time and the estimate of the time left, on a run
# directory with two finished stage reports of ten, two minutes after make started. Exits non-zero on a mismatch.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
touch "$dir/slice.json" "$dir/L1.deposited.json" "$dir/L1.deposited.vtkhdf" "$dir/other.json"
[ "$(sh "$here/progress.sh" --count "$dir")" = 2 ] || { echo "count: expected 2 stage reports" >&2; exit 1; }
t0=$(($(date +%s) - 120))
line=$(sh "$here/progress.sh" "$dir" "$t0" 0 10 layer 1/4 scrape 2>&1 </dev/null)
echo "$line"
# 120 s for 2 stages, 8 to go: 8:00 left (a second of slack for a slow clock tick)
echo "$line" | grep -Eq '^print: layer 1/4 scrape \(stage 3 of 10\), 2:0[01] elapsed, ~8:0[0-4] left$' ||
  { echo "unexpected progress line" >&2; exit 1; }
# Nothing finished in this make yet: no estimate.
line=$(sh "$here/progress.sh" "$dir" "$t0" 2 10 layer 1/4 scrape 2>&1 </dev/null)
echo "$line" | grep -Eq 'elapsed$' || { echo "an estimate without a finished stage" >&2; exit 1; }
echo "progress_test: ok"
