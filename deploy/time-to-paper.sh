#!/usr/bin/env bash
# Time to the paper's number (issue 16 §3; a benchmark, not in CI): `mixture train` over DDS
# (replay, learner, two actors, eval on loopback, on-policy) with a configuration per preset,
# one run per (preset, seed); per run the first periodic 100-episode evaluation at or below
# Table 1's MixTURE value, the learner's wall time then, the median iteration, the final §8.4
# number and the whole command's wall time. Prints a Markdown table (docs/benchmarks.md "Main
# job" records its figures); run it on a quiet machine, the times are wall times.
#   deploy/time-to-paper.sh [--configs fast|readme] [--presets "pp_easy fc_easy pcp_easy"]
#                           [--seeds "0 1 2"] [--out DIR] [--domain 174]
# --configs fast: configs/fast_<preset>.pbtxt (their own iterations); readme:
# configs/readme_<preset>.pbtxt with 60 (pp), 150 (fc) or 120 (pcp) iterations.
set -euo pipefail
source "$(dirname "$0")/env.sh"
bin="$MIXTURE_BUILD/bin/mixture"
[ -x "$bin" ] || { echo "time-to-paper: build first (deploy/test.sh)" >&2; exit 1; }
configs=fast presets="pp_easy fc_easy pcp_easy" seeds="0 1 2" out=/tmp/mixture-ttp domain=174
while [ $# -gt 0 ]; do
  case "$1" in
    --configs) configs="$2"; shift 2 ;;
    --presets) presets="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "time-to-paper: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$configs" == fast || "$configs" == readme ]] || { echo "time-to-paper: --configs is fast or readme, not '$configs'" >&2; exit 2; }
[[ "$domain" =~ ^[0-9]+$ ]] || { echo "time-to-paper: --domain '$domain' is not a number" >&2; exit 2; }
for s in $seeds; do [[ "$s" =~ ^[0-9]+$ ]] || { echo "time-to-paper: seed '$s' is not a number" >&2; exit 2; }; done
paper_of() {  # Table 1's MixTURE value
  case "$1" in
    pp_easy) echo 11.16 ;; pcp_easy) echo 13.08 ;; fc_easy) echo 22.31 ;;
    *) echo "time-to-paper: preset '$1' has no configs/${configs}_$1.pbtxt (pp_easy, pcp_easy, fc_easy)" >&2; exit 2 ;;
  esac
}
for p in $presets; do paper_of "$p" > /dev/null; done
mkdir -p "$out"
echo "| preset (paper) | seed | first 100-episode eval <= paper | learner wall time then | median s / iteration | §8.4 at the end | whole command |"
echo "|---|---|---|---|---|---|---|"
for p in $presets; do
  paper="$(paper_of "$p")"
  config="$MIXTURE_ROOT/configs/${configs}_$p.pbtxt"
  iterations=()
  if [ "$configs" == readme ]; then
    case "$p" in pp_easy) iterations=(--iterations 60) ;; fc_easy) iterations=(--iterations 150) ;; *) iterations=(--iterations 120) ;; esac
  fi
  for s in $seeds; do
    d="$out/${configs}_${p}_s$s"
    rm -rf "$d"
    start=$SECONDS
    if ! "$bin" train --config "$config" "${iterations[@]}" --seed "$s" --out "$d" --domain "$domain" \
        --quiet > "$d.log" 2>&1; then
      echo "time-to-paper: $p seed $s failed (see $d.log)" >&2; exit 1
    fi
    whole=$((SECONDS - start))
    read -r it score wall <<< "$(mixture_first_eval_at_or_below "$d" "$paper")" || true
    if [ -n "${it:-}" ]; then
      first="iteration $it ($score)"; wall="$wall s"
    else
      first="none"; wall="–"
    fi
    median="$(awk -F, 'NR > 2 {print $4}' "$d/metrics.csv" | sort -g | awk '{a[NR] = $1} END {printf "%.3f", a[int((NR + 1) / 2)]}')"
    final="$(tail -1 "$d.log" | awk '{print $2, $3, $4}')"
    echo "| $p ($paper) | $s | $first | $wall | $median | $final | $whole s |"
  done
done
