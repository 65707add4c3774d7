#!/usr/bin/env bash
# Fuzzes the readers with libFuzzer (issue 14; docs/validation/fuzzing.md): builds tests/fuzz's clang project in
# build-fuzz/ (ASan + UBSan + libFuzzer, only the reader sources), replays the seeds and the kept reproducers of
# tests/fuzz/regressions/<target>/ (fuzz_corpus_test), then runs each target for SECONDS on a copy of its seed corpus
# (tests/fuzz/corpus/<target>/, never written to) and reports executions, coverage and crash files.
# Usage, from the checkout: bench/fuzz.sh [SECONDS per target, default 600] [target ...]
#   targets: stl gcode cli units stage_file (default: all). Needs clang (scripts/install-deps.sh --fuzz).
#   BUILD=dir overrides build-fuzz; FUZZ_ARGS adds libFuzzer options (e.g. "-max_len=256 -jobs=2").
#   Exit status 1 when any target crashed (or a seed or regression fails again).
set -euo pipefail

seconds=${1:-600}
shift || true
targets=("$@")
((${#targets[@]})) || targets=(stl gcode cli units stage_file)
build=${BUILD:-build-fuzz}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

if [[ ! -f "$build/CMakeCache.txt" ]]; then
  CC=clang CXX=clang++ cmake -S tests/fuzz -B "$build" >/dev/null
fi
nice cmake --build "$build" -j2 >/dev/null

runs="$build/runs"
mkdir -p "$runs"
summary="$runs/summary.txt"
{
  echo "# bench/fuzz.sh $seconds ${targets[*]}${FUZZ_ARGS:+ (FUZZ_ARGS=$FUZZ_ARGS)}"
  echo "# $(date -u '+%Y-%m-%d %H:%M UTC') $(uname -srm), $(nproc) cores, $(clang++ --version | head -1)"
  printf '%-11s %8s %12s %8s %8s %8s  %s\n' target seconds executions exec/s cov ft result
} >"$summary"

# The seeds and the kept reproducers must pass (under the same sanitizers) before fuzzing for new crashes.
failed=0
if [[ -x "$build/fuzz_corpus_test" ]] && ! "$build/fuzz_corpus_test" >"$runs/corpus_test.log" 2>&1; then
  echo "fuzz.sh: a seed or regression reproducer fails (see $runs/corpus_test.log)" >&2
  failed=1
fi
for t in "${targets[@]}"; do
  bin="$build/fuzz_$t"
  [[ -x "$bin" ]] || { echo "fuzz.sh: no fuzz target '$t' ($bin)" >&2; exit 2; }
  dir="$runs/$t"
  rm -rf "$dir"
  mkdir -p "$dir/corpus" "$dir/artifacts"
  cp tests/fuzz/corpus/"$t"/* "$dir/corpus/"

  echo "fuzz.sh: $t for $seconds s ..." >&2
  status=0
  # shellcheck disable=SC2086 # FUZZ_ARGS is a list of options
  nice -n 10 "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$dir/artifacts/" ${FUZZ_ARGS:-} "$dir/corpus" >"$dir/fuzz.log" 2>&1 || status=$?

  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$dir/fuzz.log" | grep -o '[0-9]*$' || true)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$dir/fuzz.log" | grep -o '[0-9]*$' || true)
  time=$(grep -o 'Done [0-9]* runs in [0-9]* second' "$dir/fuzz.log" | grep -o 'in [0-9]*' | grep -o '[0-9]*' || true)
  cov=$(grep -o 'cov: [0-9]*' "$dir/fuzz.log" | tail -1 | grep -o '[0-9]*' || true)
  ft=$(grep -o 'ft: [0-9]*' "$dir/fuzz.log" | tail -1 | grep -o '[0-9]*' || true)
  crashes=$(find "$dir/artifacts" -type f | sort)
  if [[ $status -eq 0 && -z "$crashes" ]]; then
    result="no crash"
  else
    result="CRASH (exit $status): ${crashes:-see $dir/fuzz.log}"
    failed=1
  fi
  printf '%-11s %8s %12s %8s %8s %8s  %s\n' "$t" "${time:-?}" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" \
    "$result" >>"$summary"
done
cat "$summary"
exit "$failed"
