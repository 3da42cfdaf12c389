#!/usr/bin/env bash
# Reproduces rows of the paper's Table 1: trains every (preset, method, seed) with the reference
# defaults and collects the summaries. Usage:
#   deploy/run-table1.sh OUT_DIR "pp_easy pcp_easy fc_easy" "mixture ma_gail nc_ma_gail bc_dc marl" "0 1 2" [JOBS]
# Runs JOBS (default: number of cores) trainings at a time, one compute thread each (with more
# than one job, OpenBLAS and the fused update are pinned to one thread too, so parallel runs
# do not oversubscribe the cores); a run directory that already has summary.json is skipped, one with state/ is resumed.
set -euo pipefail
source "$(dirname "$0")/env.sh"
out="$1"; presets="$2"; methods="$3"; seeds="$4"; jobs="${5:-$MIXTURE_JOBS}"
bin="$MIXTURE_BUILD/bin/mixture"
threads=""; if [ "$jobs" -gt 1 ]; then threads="--blas-threads 1 --update-threads 1"; fi
[ -x "$bin" ] || { echo "run-table1: build first (deploy/test.sh or deploy/quickstart.sh)" >&2; exit 1; }
mkdir -p "$out"
for p in $presets; do for m in $methods; do for s in $seeds; do echo "$p $m $s"; done; done; done |
  xargs -P "$jobs" -L 1 bash -c '
    run="'"$out"'/$0_$1_s$2"
    if [ -f "$run/summary.json" ]; then exit 0; fi
    if [ -d "$run/state" ]; then args=(--resume "$run"); else args=(--preset "$0" --method "$1" --seed "$2" --out "$run"); fi
    "'"$bin"'" train --inprocess "${args[@]}" '"$threads"' --quiet > "$run.log" 2>&1 || echo "run-table1: $run failed (see $run.log)" >&2'
cat "$out"/*/summary.json 2>/dev/null > "$out/summaries.jsonl" || true
echo "run-table1: $(wc -l < "$out/summaries.jsonl") summaries in $out/summaries.jsonl"
