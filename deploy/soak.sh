#!/usr/bin/env bash
# Soak benchmark (issue 15 §4; not in CI): a pp_easy MixTURE `mixture train` with K actors
# while a random actor is killed with SIGKILL every --kill-every seconds; train restarts each
# (--max-restarts high enough for the whole soak). The run must end by itself with exit 0, an
# intact run directory (summary.json, metrics.csv rows 1..N, evals.csv versions increasing) and
# a policy that learned: its final steps-to-win below the random policy's.
#   deploy/soak.sh [--minutes 30] [--seconds-per-iteration 1.0] [--actors 3] [--kill-every 60]
#                  [--out DIR] [--domain 163]
# --iterations is minutes x 60 / --seconds-per-iteration (measure it on the machine first:
# the `s/it` of a progress line). Prints one summary line; exit 0 only when every check holds.
set -euo pipefail
source "$(dirname "$0")/env.sh"
bin="$MIXTURE_BUILD/bin/mixture"
[ -x "$bin" ] || { echo "soak: build first (deploy/test.sh)" >&2; exit 1; }
minutes=30 spi=1.0 actors=3 every=60 out=/tmp/mixture-soak domain=163
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes="$2"; shift 2 ;;
    --seconds-per-iteration) spi="$2"; shift 2 ;;
    --actors) actors="$2"; shift 2 ;;
    --kill-every) every="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "soak: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
iterations=$(awk -v m="$minutes" -v s="$spi" 'BEGIN { printf "%d", m * 60 / s }')
rm -rf "$out"
mkdir -p "$out"
# Each actor dies about minutes x 60 / every / actors times; leave room for bad luck.
max_restarts=$(( minutes * 60 / every + 5 ))
"$bin" train --preset pp_easy --method mixture --iterations "$iterations" --actors "$actors" \
  --max-restarts "$max_restarts" --out "$out/run" --run-id "soak-$$" --domain "$domain" \
  >"$out/train.out" 2>"$out/train.log" &
train=$!
trap 'kill -INT $train 2>/dev/null || true; wait $train 2>/dev/null || true' INT TERM
kills=0
start=$SECONDS
while kill -0 "$train" 2>/dev/null; do
  for _ in $(seq 1 "$every"); do
    kill -0 "$train" 2>/dev/null || break
    sleep 1
  done
  kill -0 "$train" 2>/dev/null || break
  mapfile -t victims < <(pgrep -P "$train" -f " actor --run-id " || true)
  [ "${#victims[@]}" -gt 0 ] || continue
  victim=${victims[$((RANDOM % ${#victims[@]}))]}
  label=$(tr '\0' ' ' <"/proc/$victim/cmdline" 2>/dev/null | grep -o -- '--id [0-9]*' || echo "pid $victim")
  kill -KILL "$victim" 2>/dev/null && kills=$((kills + 1))
  echo "$((SECONDS - start)) s: killed actor $label (pid $victim)" >>"$out/kills.log"
done
rc=0
wait "$train" || rc=$?
restarts=$(grep -cE '\] train: [a-z0-9-]+ died \(signal [0-9]+\), restarted \([0-9]+/[0-9]+\)$' "$out/train.log" || true)
trained=$(sed -n 's/.*"steps_to_win_mean": \([-0-9.e+]*\).*/\1/p' "$out/run/summary.json" 2>/dev/null | head -1)
random=$("$bin" envs stats --env pp_easy --policy random --episodes 1000 --json 2>/dev/null |
         sed -n 's/.*"mean": \([-0-9.e+]*\).*/\1/p' | head -1)
rows=$(( $(wc -l <"$out/run/metrics.csv" 2>/dev/null || echo 1) - 1 ))
ok=yes
[ "$rc" = 0 ] || ok=no
[ -n "$trained" ] || ok=no
[ "$rows" = "$iterations" ] || ok=no
awk -F, 'NR > 1 && $1 != NR - 1 { exit 1 }' "$out/run/metrics.csv" || ok=no
awk -F, 'NR > 1 { if ($1 <= last && NR > 2) exit 1; last = $1 }' "$out/run/evals.csv" || ok=no
[ -n "$trained" ] && [ -n "$random" ] && awk -v t="$trained" -v r="$random" 'BEGIN { exit !(t < r) }' || ok=no
echo "soak: $minutes min, $iterations iterations, $actors actors, $kills kills, $restarts restarts | train exit $rc |" \
     "metrics.csv rows $rows | steps-to-win $trained vs random $random | wall $((SECONDS - start)) s | ok: $ok"
[ "$ok" = yes ]
