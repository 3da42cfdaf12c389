#!/usr/bin/env bash
# Flood benchmark (issue 15 §4): K actors publishing as fast as they can (no pacing:
# --steps-per-version 10^9) into one replay, against a baseline run of one paced actor and
# that baseline beside K busy loops (the flood's CPU contention without its DDS traffic). Per
# phase: replay + learner + actors of a pp_easy MixTURE run (no eval), the replay's RSS sampled
# every second (OUT/<phase>/rss.csv), the learner's iteration times from metrics.csv, the
# replay's table and throttle counters (mixture top), and whether every process lived to the end.
# The s/it figures skip the first two iterations; compute = iteration_seconds - rollout_seconds.
#   deploy/flood.sh [--out DIR] [--actors 8] [--iterations 30] [--domain 162] [--preset pp_easy]
#                   [--pin] [--actor-nice N]
# --pin: the learner alone on CPU 0 (taskset, --update-threads 1), the replay, the actors and
# the busy loops on CPU 1 (as when actors run on cores or machines of their own: what is left
# is the flood's DDS traffic and the replay's work, not CPU contention with the learner);
# --actor-nice N runs the actors and busy loops at that niceness (default 0).
# Prints one summary line per phase and the flood / baseline ratio; the figures are recorded in
# docs/benchmarks.md.
set -euo pipefail
source "$(dirname "$0")/env.sh"
bin="$MIXTURE_BUILD/bin/mixture"
[ -x "$bin" ] || { echo "flood: build first (deploy/test.sh)" >&2; exit 1; }
out=/tmp/mixture-flood actors=8 iterations=30 domain=162 preset=pp_easy pin=0 actor_nice=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --actors) actors="$2"; shift 2 ;;
    --iterations) iterations="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --preset) preset="$2"; shift 2 ;;
    --pin) pin=1; shift ;;
    --actor-nice) actor_nice="$2"; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "flood: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ "$pin" = 0 ] || [ "$(nproc)" -ge 2 ] || { echo "flood: --pin needs 2 CPUs" >&2; exit 2; }
[[ "$actor_nice" =~ ^-?[0-9]+$ ]] || { echo "flood: --actor-nice must be an integer" >&2; exit 2; }
# Wrappers: where each kind of process runs.
learner_cpu=() side_cpu=() learner_flags=()
if [ "$pin" = 1 ]; then
  learner_cpu=(taskset -c 0) side_cpu=(taskset -c 1) learner_flags=(--update-threads 1)
fi
actor_run=("${side_cpu[@]}" nice -n "$actor_nice")
rm -rf "$out"
mkdir -p "$out"

pids=()
stop_all() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  pids=()
}
trap stop_all INT TERM EXIT

rss_kib() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }

# phase NAME ACTORS STEPS_PER_VERSION [HOGS]: one run (with HOGS busy-loop processes beside it);
# prints its summary line.
phase() {
  local name="$1" k="$2" per_version="$3" hogs="${4:-0}" dir="$out/$1"
  local run_id="flood-$name-$$"
  "$bin" train --prepare --out "$dir" --run-id "$run_id" --preset "$preset" --method mixture \
    --iterations "$iterations" --quiet >/dev/null
  local demos
  demos=$(ls "$dir"/demos*.demo 2>/dev/null | head -1 || true)
  local addr=(--run-id "$run_id" --domain "$domain")
  "${side_cpu[@]}" "$bin" replay "${addr[@]}" --config "$dir/config.pbtxt" ${demos:+--demos "$demos"} >"$dir/logs/replay.log" 2>&1 &
  local replay=$!
  pids+=($replay)
  "${learner_cpu[@]}" "$bin" learner "${addr[@]}" --dir "$dir" "${learner_flags[@]}" >"$dir/logs/learner.log" 2>&1 &
  local learner=$!
  pids+=($learner)
  local envs
  envs=$(sed -n 's/^num_envs: //p' "$dir/config.pbtxt")
  envs=$(( ${envs:-8} / k > 0 ? ${envs:-8} / k : 1 ))
  for i in $(seq 0 $((k - 1))); do
    "${actor_run[@]}" "$bin" actor "${addr[@]}" --config "$dir/config.pbtxt" --id "$i" --envs "$envs" \
      --steps-per-version "$per_version" >"$dir/logs/actor-$i.log" 2>&1 &
    pids+=($!)
  done
  for _ in $(seq 1 "$hogs"); do
    "${actor_run[@]}" bash -c 'while :; do :; done' &
    pids+=($!)
  done
  echo "seconds,iterations,replay_rss_kib" >"$dir/rss.csv"
  local t0=$SECONDS rows=0
  while [ "$rows" -lt "$iterations" ]; do
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || { echo "flood: $name: process $p died" >&2; exit 1; }; done
    echo "$((SECONDS - t0)),$rows,$(rss_kib "$replay")" >>"$dir/rss.csv"
    sleep 1
    [ ! -f "$dir/metrics.csv" ] || rows=$(( $(wc -l <"$dir/metrics.csv") - 1 ))
    [ $((SECONDS - t0)) -lt 1800 ] || { echo "flood: $name: timed out" >&2; exit 1; }
  done
  "$bin" top "${addr[@]}" --once --json --wait 2 >"$dir/top.json" 2>/dev/null || true
  local alive=yes
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || alive=no; done
  stop_all
  # Iteration times without the first two (start-up), and the compute part (without the wait).
  local it
  it=$(awk -F, 'NR > 3 { n++; s += $4; c += $4 - $17 } END { printf "%.3f %.3f", s / n, c / n }' "$dir/metrics.csv")
  local rss
  rss=$(awk -F, 'NR > 1 { if (!first && $2 > 0) first = $3; if ($3 > max) max = $3; last = $3 }
                 END { printf "%.1f %.1f %.1f", first / 1024, max / 1024, last / 1024 }' "$dir/rss.csv")
  local table
  table=$(python3 - "$dir/top.json" <<'EOF'
import json, sys
try:
    r = json.load(open(sys.argv[1])).get("replay/0", {})
except Exception:
    r = {}
keys = ["online_steps", "inserted_steps", "throttled_steps", "evicted_steps", "stale_steps", "dropped_invalid"]
print(" ".join(f"{k}={r.get(k, -1):.0f}" for k in keys))
EOF
)
  echo "${it% *}" >"$dir/s_per_it"
  echo "$name: actors $k | s/it ${it% *} (compute ${it#* }) | replay RSS MiB at iteration 1/max/last $rss | $table | all alive: $alive"
}

# baseline: one paced actor (as `mixture train --actors 1`); cpu: the same with as many busy
# loops as the flood has actors (CPU contention alone, no replay load); flood: K unpaced actors.
phase baseline 1 0
phase cpu 1 0 "$actors"
phase flood "$actors" 1000000000
awk -v b="$(cat "$out/baseline/s_per_it")" -v f="$(cat "$out/flood/s_per_it")" \
  'BEGIN { printf "flood / baseline iteration time: %.2f\n", f / b }'
