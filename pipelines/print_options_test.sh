#!/bin/sh
# Test of the print's PRINT_FIDELITY and PRINT_RESUME (pipelines/print.mk), on the commands make would run
# (make -n, nothing runs): without them every deposit takes --method geometric and no stage --fidelity or
# --resume; PRINT_FIDELITY=fast gives deposit, scan and cool --fidelity fast and leaves the method to the preset
# (PRINT_METHOD still wins); PRINT_RESUME=yes gives the 24 deposit, scan, cool and stress commands of 6 layers
# --resume (the finished part comes with the last layer's stress, lpbf-stress --part); `make -f Makefile.workflow print` runs its sub-make two stages at a time (-j2), PRINT_JOBS=1 one at a
# time, and leaves a -j of the caller's alone. Exits non-zero on a mismatch.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
commands() { make -s -n -C "$here" -f Makefile.workflow print-run PRINT_RUN="$dir/run" "$@" 2>/dev/null; }
count() { commands "$@" | grep -c -- "$PATTERN" || true; }
fail() { echo "print_options_test: $*" >&2; exit 1; }

PATTERN="lpbf-deposit.*--method geometric"; [ "$(count)" = 6 ] || fail "the default print's deposits lack --method geometric"
PATTERN="--fidelity"; [ "$(count)" = 0 ] || fail "a --fidelity without PRINT_FIDELITY"
PATTERN="--resume"; [ "$(count)" = 0 ] || fail "a --resume without PRINT_RESUME"

PATTERN="--fidelity fast"; [ "$(count PRINT_FIDELITY=fast)" = 18 ] || fail "PRINT_FIDELITY=fast: not 6 deposits, scans and cools"
PATTERN="lpbf-deposit.*--method"; [ "$(count PRINT_FIDELITY=fast)" = 0 ] || fail "PRINT_FIDELITY: the method is the preset's"
PATTERN="lpbf-deposit.*--method dem"; [ "$(count PRINT_FIDELITY=fast PRINT_METHOD=dem)" = 6 ] ||
  fail "PRINT_METHOD does not override the preset"
PATTERN="lpbf-stress.*--fidelity"; [ "$(count PRINT_FIDELITY=fast)" = 0 ] || fail "lpbf-stress has no presets"

PATTERN="--resume"; [ "$(count PRINT_RESUME=yes)" = 24 ] || fail "PRINT_RESUME=yes: not 24 stages with --resume"
PATTERN="lpbf-stress.*--part "; [ "$(count)" = 1 ] || fail "not one stress run (the last layer's) making the finished part"

# The workflow target's sub-make (the line that calls print-run), as make -n prints it.
submake() { make -s -n -C "$here" -f Makefile.workflow "$@" PRINT_RUN="$dir/run" 2>/dev/null | grep -- "-f Makefile.workflow print-run" | head -1; }
submake print | grep -q -- "-j2 -f" || fail "print: the sub-make is not -j2: $(submake print)"
submake print PRINT_JOBS=1 | grep -q -- "-j1 -f" || fail "PRINT_JOBS=1: the sub-make is not -j1: $(submake print PRINT_JOBS=1)"
! submake -j3 print | grep -q -- "-j[0-9]* -f" || fail "make -j3: the sub-make's -j was forced: $(submake -j3 print)"
echo "print options: ok"
