#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz: clang, ASan + UBSan, MIXTURE_FUZZ=ON in build-fuzz/)
# and runs each for a bounded time, one at a time, at nice 10 (docs/security.md, "Fuzzing").
#   deploy/fuzz.sh [--seconds N | --runs N] [--keep-going] [--build-only | --no-build] [TARGET...]
# Default: every target for 60 s. Each run starts from build-fuzz/corpus/TARGET (seeded by
# fuzz_seeds and tests/fuzz/seeds/TARGET, grown by the runs) and keeps whatever it finds (crash-*,
# leak-*, timeout-*, oom-*: the input) in build-fuzz/findings/TARGET/; a run stops at its first
# finding, with --keep-going (libFuzzer's fork mode, one job) it goes on to the limit. Prints one
# line per target (executions, seconds, executions/s, result); exits 1 when any target found
# something.
# Needs clang and libfuzzer-14-dev (deploy/setup.sh --fuzz installs them).
set -euo pipefail
source "$(dirname "$0")/env.sh"
FUZZ_BUILD="${MIXTURE_FUZZ_BUILD:-$MIXTURE_ROOT/build-fuzz}"
TARGETS_ALL=(demo_file_fuzz weights_file_fuzz manifest_fuzz config_fuzz dds_messages_fuzz
             record_http_fuzz study_http_fuzz study_files_fuzz state_file_fuzz)
seconds=60 runs="" keep_going=0 build_only=0 build=1 targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --build-only) build_only=1; shift ;;
    --no-build) build=0; shift ;;  # run the binaries build-fuzz/ holds
    --keep-going) keep_going=1; shift ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    -*) echo "fuzz: unknown flag $1 (--seconds N, --runs N, --keep-going, --build-only, --no-build)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=("${TARGETS_ALL[@]}")
for t in "${targets[@]}"; do
  [[ " ${TARGETS_ALL[*]} " == *" $t "* ]] || { echo "fuzz: unknown target $t (${TARGETS_ALL[*]})" >&2; exit 2; }
done
command -v clang++ >/dev/null || { echo "fuzz: clang++ not found (deploy/setup.sh --fuzz)" >&2; exit 1; }

# Largest input per target: a few records / requests; bigger inputs only slow the search.
max_len() {
  case "$1" in
    demo_file_fuzz|state_file_fuzz) echo 65536 ;;
    weights_file_fuzz|record_http_fuzz|study_http_fuzz) echo 4096 ;;
    *) echo 16384 ;;
  esac
}
# state_file_fuzz runs without LeakSanitizer: LibTorch 1.13 leaks its zip reader's state on
# every archive it refuses after opening it (tests/fuzz/findings-libtorch/), which would stop the
# run at once; ASan's memory errors still stop it.
asan_options() {
  case "$1" in
    state_file_fuzz) echo "detect_leaks=0:allocator_may_return_null=0" ;;
    *) echo "$ASAN_OPTIONS" ;;
  esac
}

if [ "$build" -eq 1 ]; then
  cmake -S "$MIXTURE_ROOT" -B "$FUZZ_BUILD" -DMIXTURE_FUZZ=ON -DCMAKE_C_COMPILER=clang \
        -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  # One build at a time on a shared machine (the lock the main build takes too).
  flock /tmp/mixture-build.lock cmake --build "$FUZZ_BUILD" -j "$MIXTURE_JOBS" --target fuzz_seeds "${targets[@]}"
fi
[ "$build_only" -eq 0 ] || exit 0
for t in fuzz_seeds "${targets[@]}"; do
  [ -x "$FUZZ_BUILD/bin/$t" ] || { echo "fuzz: $FUZZ_BUILD/bin/$t not built (run without --no-build)" >&2; exit 1; }
done

seeds="$FUZZ_BUILD/seeds"
rm -rf "$seeds"
ASAN_OPTIONS=detect_leaks=0 "$FUZZ_BUILD/bin/fuzz_seeds" "$seeds"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
found=0
printf '%-20s %12s %8s %10s  %s\n' target executions seconds exec/s result
for t in "${targets[@]}"; do
  corpus="$FUZZ_BUILD/corpus/$t" findings="$FUZZ_BUILD/findings/$t" log="$FUZZ_BUILD/logs/$t.log"
  mkdir -p "$corpus" "$findings" "$(dirname "$log")"
  for d in "$seeds/$t" "$MIXTURE_ROOT/tests/fuzz/seeds/$t"; do
    [ -d "$d" ] && cp -n "$d"/* "$corpus"/ 2>/dev/null || true
  done
  limit=(-max_total_time="$seconds")
  [ -z "$runs" ] || limit=(-runs="$runs")
  [ "$keep_going" -eq 0 ] || limit+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
  start=$(date +%s.%N)
  set +e
  ASAN_OPTIONS="$(asan_options "$t")" nice -n 10 "$FUZZ_BUILD/bin/$t" "${limit[@]}" -max_len="$(max_len "$t")" \
    -rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10 -print_final_stats=1 -artifact_prefix="$findings/" \
    "$corpus" >"$log" 2>&1
  rc=$?
  set -e
  wall=$(echo "$(date +%s.%N) - $start" | bc)
  if [ "$keep_going" -eq 0 ]; then
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  else  # fork mode: the parent's last "#EXECS: cov: ..." line
    execs=$(grep -oE '^#[0-9]+: cov:' "$log" | tail -1 | grep -oE '[0-9]+' || echo "?")
    rate=$([ "$execs" = "?" ] && echo "?" || echo "$execs / $wall" | bc)
  fi
  result="ok"
  if [ "$rc" -ne 0 ] || [ -n "$(ls -A "$findings")" ]; then
    found=1
    result="FINDING (rc $rc): $(ls "$findings" | head -3 | tr '\n' ' ')in $findings; log $log"
  fi
  printf '%-20s %12s %8.0f %10s  %s\n' "$t" "$execs" "$wall" "$rate" "$result"
done
exit "$found"
