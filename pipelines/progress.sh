#!/bin/sh
# The print's progress line: which stage runs, how many of the print's stages are done, time elapsed since make
# started and an estimate of the time left (the mean time of the stages this make has finished, times the stages
# still to run; stages differ in cost, so it is a rough guide). On a terminal the line is rewritten in place
# (stderr); elsewhere (logs, CI) one line per stage.
# usage: progress.sh --count RUN                      stage reports already in RUN
#        progress.sh RUN T0 DONE0 TOTAL WHAT...       before a stage (T0: make's start, DONE0: --count then)
#        progress.sh --done RUN T0                    after the last stage
count() {
  ls "$1" 2>/dev/null | grep -cE '^(slice|part|part\.stressed|L[0-9]+\.(deposited|scraped|scanned|cooled|stressed))\.json$'
}
clock() { printf '%d:%02d' $(($1 / 60)) $(($1 % 60)); }
say() {
  if [ -t 2 ]; then printf '\r\033[K%s' "$1" >&2; else printf '%s\n' "$1" >&2; fi
}
case "$1" in
--count)
  count "$2"
  ;;
--done)
  elapsed=$(($(date +%s) - $3))
  say "print: done, $(clock $elapsed) elapsed"
  [ -t 2 ] && printf '\n' >&2
  ;;
*)
  run=$1 t0=$2 done0=$3 total=$4
  shift 4
  done=$(count "$run")
  elapsed=$(($(date +%s) - t0))
  left=""
  ran=$((done - done0))
  if [ "$ran" -gt 0 ] && [ "$total" -gt "$done" ]; then left=", ~$(clock $((elapsed * (total - done) / ran))) left"; fi
  say "print: $* (stage $((done + 1)) of $total), $(clock $elapsed) elapsed$left"
  ;;
esac
exit 0
