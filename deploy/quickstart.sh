#!/usr/bin/env bash
# Set-up if needed, build, and run the main job: MixTURE on pp_easy over DDS (replay, learner,
# two actors and eval as child processes on loopback) with the fast configuration
# (configs/fast_pp_easy.pbtxt: the reference README's attention communication + attention reverse
# model and combined BC + PPO, with half the rollout, twice the lr and ten times the BC weight),
# 60 iterations, strictly on-policy, then the paper's evaluation protocol; prints the
# steps-to-win beside the paper's Table 1 value. About 15 s of training on 2 cores.
#   deploy/quickstart.sh [RUN_DIR]   (default out/quickstart; a finished run there is reported,
#                                     an interrupted one resumed)
set -euo pipefail
case "${1:-}" in -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
source "$(dirname "$0")/env.sh"
"$MIXTURE_ROOT/deploy/setup.sh"
mixture_build --target mixture
out="${1:-$MIXTURE_ROOT/out/quickstart}"
bin="$MIXTURE_BUILD/bin/mixture"
if [ -f "$out/summary.json" ]; then
  echo "quickstart: $out already holds a finished run (another RUN_DIR trains afresh)"
elif [ -d "$out/state" ]; then
  "$bin" train --resume "$out"
else
  "$bin" train --config "$MIXTURE_ROOT/configs/fast_pp_easy.pbtxt" --iterations 60 \
    --max-policy-lag 0 --out "$out"
fi
# The run's final number beside the paper's (the table of `mixture results`, docs/results.md).
"$bin" results --runs "$out" --out "$out/results.md" > /dev/null
row="$(grep '^| pp_easy | mixture' "$out/results.md")"
ours="$(printf '%s' "$row" | awk -F'|' '{print $5}' | grep -o '\*\*[0-9.]*\*\*' | tr -d '*')"
paper="$(printf '%s' "$row" | awk -F'|' '{print $6}' | tr -d ' ')"
echo "quickstart: steps-to-win $ours on the evaluation protocol (10 x 100 episodes of the best" \
     "checkpoint); the paper's MixTURE on pp_easy: $paper (lower is better; random policy 19.9)."
# When the periodic 100-episode evaluations first reached the paper's number.
read -r first _ wall <<< "$(mixture_first_eval_at_or_below "$out" "$paper")" || true
if [ -n "${first:-}" ]; then
  echo "quickstart: the periodic evaluations first reached $paper or below at iteration $first," \
       "${wall:-?} s into training."
fi
echo "quickstart: run directory $out (summary.json, metrics.csv, evals.csv, best/)"
