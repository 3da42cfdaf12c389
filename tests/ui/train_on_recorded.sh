#!/usr/bin/env bash
# Trains MixTURE on the pp_easy rounds that the browser test (ui_browser_record) recorded by
# pressing the expert's keys, and checks that the learned policy beats the random one clearly:
# its final steps-to-win (the §8.4 protocol) at least 2 steps below the random policy's.
#   tests/ui/train_on_recorded.sh MIXTURE_BIN RECORDED.demo WORK_DIR [ITERATIONS]
set -euo pipefail
bin="$1"; demos="$2"; work="$3"; iterations="${4:-60}"
[ -f "$demos" ] || { echo "FAIL: $demos missing (run ui_browser_record first)"; exit 1; }
"$bin" demos validate "$demos" --env pp_easy
inspect=$("$bin" demos inspect "$demos")
echo "$inspect"
grep -q "source DEMO_SOURCE_HUMAN" <<<"$inspect" || { echo "FAIL: inspect does not say HUMAN"; exit 1; }
grep -q "demonstration time per step: mean" <<<"$inspect" || { echo "FAIL: inspect shows no time per step"; exit 1; }
rm -rf "$work"; mkdir -p "$work"
cat > "$work/config.pbtxt" <<CFG
preset: "pp_easy"
method: "mixture"
iterations: $iterations
demo_file: "$(realpath "$demos")"
CFG
"$bin" train --inprocess --config "$work/config.pbtxt" --out "$work/run" --quiet \
  --threads 1 --update-threads 1 > "$work/train.log" 2>&1 || { tail -5 "$work/train.log"; exit 1; }
trained=$("$bin" eval --checkpoint "$work/run/best" --json | sed -n 's/.*"steps_to_win_mean": \([0-9.]*\).*/\1/p')
random=$("$bin" envs stats --env pp_easy --policy random --episodes 1000 --json | sed -n 's/.*"mean": \([0-9.]*\).*/\1/p')
echo "trained on $(basename "$demos"): steps-to-win $trained; random policy $random"
awk -v t="$trained" -v r="$random" 'BEGIN { exit !(t != "" && r != "" && t + 2 <= r) }' ||
  { echo "FAIL: the policy trained on recorded rounds ($trained) does not beat random ($random) by 2 steps"; exit 1; }
echo "ok: trained policy beats random by $(awk -v t="$trained" -v r="$random" 'BEGIN { printf "%.2f", r - t }') steps"
