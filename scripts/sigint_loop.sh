#!/usr/bin/env bash
# The Ctrl-C test of the ROS runner, N times in a row (default 20) while every core is kept
# busy by a spinning process: `scripts/sigint_loop.sh [N]` (not part of `make test`).
# Prints one line per run (pass/fail, wall seconds) and the tally; exit status 1 on any failure.
set -u
cd "$(dirname "$0")/.."
N=${1:-20}
CORES=$(nproc)
PY=.venv/bin/python
TEST="test/test_run_ros.py::test_ctrl_c_stops_the_run_and_finalizes_the_recording"
burners=()
for _ in $(seq 1 "$CORES"); do
  $PY -c "while True: pass" &
  burners+=($!)
done
cleanup() { for pid in "${burners[@]}"; do kill "$pid" 2>/dev/null; done; }
trap cleanup EXIT
pass=0
fail=0
for i in $(seq 1 "$N"); do
  start=$(date +%s.%N)
  if $PY -m pytest -q -p no:cacheprovider "$TEST" > "/tmp/sigint_loop_$i.log" 2>&1; then
    pass=$((pass + 1)); verdict=pass
  else
    fail=$((fail + 1)); verdict="FAIL (log /tmp/sigint_loop_$i.log)"
  fi
  printf 'run %2d: %s, %.1f s\n' "$i" "$verdict" "$(echo "$(date +%s.%N) - $start" | bc)"
done
echo "$pass of $N passed with $CORES busy-loop processes on $CORES cores"
[ "$fail" -eq 0 ]
