#!/usr/bin/env bash
# Reproduces rows of the paper's Table 1: trains every (preset, method, seed) cell with the
# reference defaults and collects the summaries (docs/results.md, "Regenerating").
#
#   deploy/run-table1.sh OUT_DIR "PRESETS" "METHODS" "SEEDS" [JOBS] [--shard I/N] [--print-jobs]
#   e.g. deploy/run-table1.sh out/table1 "pp_hard pcp_hard" "mixture ma_gail" "0 1 2" 2
#
# Each cell trains in OUT_DIR/<preset>_<method>_s<seed>/ (log: the same name + .log). A cell
# with summary.json is skipped, one with state/ is resumed (--resume), so the script can be
# stopped at any time (Ctrl-C, kill) and run again with the same arguments.
# JOBS         trainings at a time (default: one per core). With more than one, each gets
#              --blas-threads 1 --update-threads 1 so parallel runs do not oversubscribe cores.
# --shard I/N  run only the cells whose position in the list (presets x methods x seeds, in
#              that order, counted from 0) is I modulo N: N hosts sharing OUT_DIR (NFS) each
#              run `--shard 0/N` ... `--shard N-1/N`. A cell being trained holds
#              OUT_DIR/<cell>.lock (flock), and a second process that reaches it skips it.
# --print-jobs print one shell command per unfinished cell instead of running them: job lines
#              for a batch scheduler, e.g. a Slurm array (docs/scaling.md):
#                deploy/run-table1.sh OUT ... --print-jobs > jobs.txt
#                sbatch --array=1-$(wc -l < jobs.txt) --cpus-per-task=1 \
#                  --wrap 'sed -n "${SLURM_ARRAY_TASK_ID}p" jobs.txt | bash'
# Environment: MIXTURE_BUILD (the build folder; default build/), CYCLONEDDS_URI.
set -euo pipefail
source "$(dirname "$0")/env.sh"

die() { echo "run-table1: $*" >&2; exit 2; }
usage() { sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; }

positional=(); shard_i=0; shard_n=1; print_jobs=0
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --shard) [ $# -ge 2 ] || die "--shard needs I/N"; spec="$2"; shift 2
             [[ "$spec" =~ ^([0-9]+)/([0-9]+)$ ]] || die "--shard '$spec' is not I/N (e.g. 0/2)"
             shard_i="${BASH_REMATCH[1]}"; shard_n="${BASH_REMATCH[2]}"
             [ "$shard_n" -ge 1 ] && [ "$shard_i" -lt "$shard_n" ] ||
               die "--shard $spec: need 0 <= I < N" ;;
    --print-jobs) print_jobs=1; shift ;;
    --*) die "unknown option '$1' (see --help)" ;;
    *) positional+=("$1"); shift ;;
  esac
done
[ "${#positional[@]}" -ge 4 ] && [ "${#positional[@]}" -le 5 ] ||
  die "usage: run-table1.sh OUT_DIR \"PRESETS\" \"METHODS\" \"SEEDS\" [JOBS] [--shard I/N] [--print-jobs]"
out="${positional[0]}"; presets="${positional[1]}"; methods="${positional[2]}"
seeds="${positional[3]}"; jobs="${positional[4]:-$MIXTURE_JOBS}"
[[ "$jobs" =~ ^[1-9][0-9]*$ ]] || die "JOBS '$jobs' is not a positive integer"
for s in $seeds; do [[ "$s" =~ ^[0-9]+$ ]] || die "seed '$s' is not a non-negative integer"; done
[ -n "$presets" ] && [ -n "$methods" ] && [ -n "$seeds" ] || die "PRESETS, METHODS and SEEDS must not be empty"
bin="$MIXTURE_BUILD/bin/mixture"
threads=""; if [ "$jobs" -gt 1 ]; then threads="--blas-threads 1 --update-threads 1"; fi
[ -x "$bin" ] || die "no $bin: build first (deploy/test.sh or deploy/quickstart.sh)"
mkdir -p "$out"
out="$(cd "$out" && pwd)"

# This host's cells, in list order, and the command of each.
cells=(); k=0
for p in $presets; do for m in $methods; do for s in $seeds; do
  if [ $((k % shard_n)) -eq "$shard_i" ]; then cells+=("$p $m $s"); fi
  k=$((k + 1))
done; done; done
cell_command() {  # preset method seed -> the training command of that cell
  local run="$out/$1_$2_s$3"
  if [ -d "$run/state" ]; then
    echo "\"$bin\" train --inprocess --resume \"$run\" $threads --quiet > \"$run.log\" 2>&1"
  else
    echo "\"$bin\" train --inprocess --preset $1 --method $2 --seed $3 --out \"$run\" $threads --quiet > \"$run.log\" 2>&1"
  fi
}
todo=(); done_count=0
for c in "${cells[@]}"; do
  set -- $c
  if [ -f "$out/$1_$2_s$3/summary.json" ]; then done_count=$((done_count + 1)); else todo+=("$c"); fi
done
if [ "$print_jobs" -eq 1 ]; then
  for c in "${todo[@]}"; do set -- $c; cell_command "$1" "$2" "$3"; done
  exit 0
fi
echo "run-table1: $k cells in the list, ${#cells[@]} for shard $shard_i/$shard_n:" \
     "$done_count finished, ${#todo[@]} to train ($jobs at a time)" >&2

export out
export -f cell_command
export bin threads
printf '%s\n' "${todo[@]}" | grep -v '^$' | xargs -r -P "$jobs" -L 1 bash -c '
  run="$out/$0_$1_s$2"
  exec 9> "$run.lock"
  if ! flock -n 9; then echo "run-table1: $run is being trained elsewhere, skipped" >&2; exit 0; fi
  if [ -f "$run/summary.json" ]; then exit 0; fi
  echo "run-table1: training $run" >&2
  if bash -c "$(cell_command "$0" "$1" "$2")"; then
    echo "run-table1: $run finished" >&2
  else
    echo "run-table1: $run failed (see $run.log)" >&2
  fi'
cat "$out"/*/summary.json 2>/dev/null > "$out/summaries.jsonl" || true
echo "run-table1: $(wc -l < "$out/summaries.jsonl") summaries in $out/summaries.jsonl"
