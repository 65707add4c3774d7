#!/bin/sh
# Test of pipelines/progress.sh: the stage's place, the elapsed time and the estimate of the time left, two minutes
# after make started with two stages run, whatever stage files the run directory already holds. Exits non-zero on
# a mismatch.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
touch "$dir/slice.json" "$dir/L1.deposited.json" "$dir/L9.cooled.json"  # an earlier run's reports count for nothing
t0=$(($(date +%s) - 120))
line=$(sh "$here/progress.sh" "$dir" "$t0" 7 10 layer 2/2 deposit 2>&1 </dev/null)
echo "$line" | grep -Eq '^print: layer 2/2 deposit \(stage 7 of 10\), 2:0[01] elapsed$' ||
  { echo "unexpected first line (no estimate before a stage has run): $line" >&2; exit 1; }
sh "$here/progress.sh" "$dir" "$t0" 8 10 layer 2/2 scrape >/dev/null 2>&1 </dev/null
line=$(sh "$here/progress.sh" "$dir" "$t0" 9 10 layer 2/2 scan 2>&1 </dev/null)
echo "$line"
# 120 s for the 2 stages this make has run, stages 9 and 10 to come: 2:00 left (a second of slack for the clock)
echo "$line" | grep -Eq '^print: layer 2/2 scan \(stage 9 of 10\), 2:0[01] elapsed, ~2:0[01] left$' ||
  { echo "unexpected progress line: $line" >&2; exit 1; }
sh "$here/progress.sh" --done "$dir" "$t0" 2>/dev/null </dev/null
[ ! -e "$dir/.progress-$t0" ] || { echo "--done left its log" >&2; exit 1; }
echo "progress_test: ok"
