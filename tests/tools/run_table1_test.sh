#!/usr/bin/env bash
# deploy/run-table1.sh's bookkeeping (issue 16 §2): sharding covers every cell exactly once,
# finished cells are skipped, interrupted ones resumed, a cell locked by another host is left
# alone, --print-jobs prints the unfinished ones, bad arguments are refused with one line.
# The trainings are a stand-in binary that records its arguments (the real trainings are the
# campaign's; this tests only the script's choices).
#   tests/tools/run_table1_test.sh WORK_DIR
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
work="${1:?usage: run_table1_test.sh WORK_DIR}"
rm -rf "$work"; mkdir -p "$work/build/bin"
fail() { echo "FAIL: $*" >&2; exit 1; }
script="$root/deploy/run-table1.sh"

# Stand-in for `mixture train`: logs its arguments, writes summary.json into --out / --resume.
cat > "$work/build/bin/mixture" <<'BIN'
#!/usr/bin/env bash
echo "$*" >> "$(dirname "$0")/../calls.txt"
dir=""
while [ $# -gt 0 ]; do case "$1" in --out|--resume) dir="$2"; shift 2 ;; *) shift ;; esac; done
mkdir -p "$dir"; echo '{"steps_to_win": 1}' > "$dir/summary.json"
BIN
chmod +x "$work/build/bin/mixture"
export MIXTURE_BUILD="$work/build"
calls="$work/build/calls.txt"
out="$work/out"
P="pp_easy fc_easy"; M="mixture marl"; S="0 1 2"   # 12 cells

# --print-jobs: one line per cell, nothing run.
n=$("$script" "$out" "$P" "$M" "$S" 1 --print-jobs | wc -l)
[ "$n" -eq 12 ] || fail "--print-jobs printed $n lines, want 12"
[ ! -e "$calls" ] || fail "--print-jobs ran a training"

# Shards 0/3, 1/3, 2/3 are disjoint and together the 12 cells.
for i in 0 1 2; do "$script" "$out" "$P" "$M" "$S" 2 --shard "$i/3" --print-jobs; done |
  grep -o -- '--out "[^"]*"' | sort > "$work/shards.txt"
[ "$(wc -l < "$work/shards.txt")" -eq 12 ] || fail "shards cover $(wc -l < "$work/shards.txt") cells, want 12"
[ "$(sort -u "$work/shards.txt" | wc -l)" -eq 12 ] || fail "shards overlap"

# A cell interrupted earlier (state/, no summary) is resumed; one held by another host skipped.
mkdir -p "$out/fc_easy_marl_s2/state"
exec 8> "$out/pp_easy_marl_s1.lock"; flock -n 8 || fail "could not take the lock"
"$script" "$out" "$P" "$M" "$S" 2 2> "$work/run1.err"
exec 8>&-
[ "$(wc -l < "$calls")" -eq 11 ] || fail "first pass trained $(wc -l < "$calls") cells, want 11"
grep -q -- "--resume $out/fc_easy_marl_s2" "$calls" || fail "the interrupted cell was not resumed"
grep -q -- "--out $out/fc_easy_marl_s2" "$calls" && fail "the interrupted cell was restarted from scratch"
grep -q "pp_easy_marl_s1 is being trained elsewhere" "$work/run1.err" || fail "the locked cell was not reported"
[ ! -e "$out/pp_easy_marl_s1/summary.json" ] || fail "the locked cell was trained"
grep -q -- "--blas-threads 1 --update-threads 1" "$calls" || fail "2 jobs without one thread each"

# Second pass: only the cell that was locked is left.
"$script" "$out" "$P" "$M" "$S" 1 2> "$work/run2.err"
[ "$(wc -l < "$calls")" -eq 12 ] || fail "second pass trained $(( $(wc -l < "$calls") - 11 )) cells, want 1"
tail -1 "$calls" | grep -q -- "--seed 1 --out $out/pp_easy_marl_s1" || fail "second pass trained the wrong cell"
grep -q -- "--blas-threads" <(tail -1 "$calls") && fail "1 job pinned to one thread"
[ "$("$script" "$out" "$P" "$M" "$S" --print-jobs | wc -l)" -eq 0 ] || fail "finished cells still listed"
[ "$(wc -l < "$out/summaries.jsonl")" -eq 12 ] || fail "summaries.jsonl has $(wc -l < "$out/summaries.jsonl") lines"

# Bad arguments: one line each, exit 2.
for bad in "--shard 3/3" "--shard x" "--frobnicate" "0"; do
  set +e; err=$("$script" "$out" "$P" "$M" "$S" $bad 2>&1 >/dev/null); rc=$?; set -e
  if [ "$bad" = "0" ]; then want="JOBS '0'"; else want="run-table1:"; fi
  [ "$rc" -eq 2 ] || fail "'$bad' exited $rc, want 2"
  [ "$(printf '%s\n' "$err" | wc -l)" -eq 1 ] || fail "'$bad' printed more than one line: $err"
  printf '%s' "$err" | grep -q "$want" || fail "'$bad' said: $err"
done
"$script" --help | grep -q -- "--shard I/N" || fail "--help does not describe --shard"
echo "run_table1_test: all checks passed"
