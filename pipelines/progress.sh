#!/bin/sh
# The print's progress line: the stage that starts, its place among the print's stages, the time since make
# started and an estimate of the time left (the mean time of the stages this make has run, times the stages still
# to come; stages differ in cost, so it is a rough guide). On a terminal the line is rewritten in place (stderr);
# elsewhere (logs, CI) one line per stage. Never fails the build.
# usage: progress.sh RUN T0 STAGE TOTAL WHAT...   before stage STAGE of TOTAL (T0: make's start, date +%s)
#        progress.sh --done RUN T0                after the last stage
clock() { printf '%d:%02d' $(($1 / 60)) $(($1 % 60)); }
say() {
  if [ -t 2 ]; then printf '\r\033[K%s' "$1" >&2; else printf '%s\n' "$1" >&2; fi
}
if [ "$1" = --done ]; then
  elapsed=$(($(date +%s) - $3))
  rm -f "$2/.progress-$3"
  say "print: done, $(clock $elapsed) elapsed"
  if [ -t 2 ]; then printf '\n' >&2; fi
  exit 0
fi
run=$1 t0=$2 stage=$3 total=$4
shift 4
log="$run/.progress-$t0"  # one line per stage this make has started
ran=$(cat "$log" 2>/dev/null | wc -l)
echo "$stage" >>"$log" 2>/dev/null || :
elapsed=$(($(date +%s) - t0))
left=""
if [ "$ran" -gt 0 ]; then left=", ~$(clock $((elapsed * (total - stage + 1) / ran))) left"; fi
say "print: $* (stage $stage of $total), $(clock $elapsed) elapsed$left"
exit 0
