#!/usr/bin/env bash
# A hand-started run survives kill -9 of its roles (issue 30 §4): deploy/launch-local.sh starts
# replay, learner, eval and one actor, each under deploy/env.sh's mixture_supervise; the actor
# and then the learner are killed with SIGKILL, each is restarted (the learner from OUT/state),
# and the run reaches its last iteration (launch-local.sh exits 0 when the learner is done).
#   tests/tools/launch_supervise_test.sh MIXTURE_BIN WORK_DIR
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
bin="${1:?usage: launch_supervise_test.sh MIXTURE_BIN WORK_DIR}"
work="${2:?usage: launch_supervise_test.sh MIXTURE_BIN WORK_DIR}"
rm -rf "$work"; mkdir -p "$work"
export MIXTURE_BUILD="$(dirname "$(dirname "$bin")")"
export CYCLONEDDS_URI="${CYCLONEDDS_URI:-file://$root/deploy/cyclonedds.xml}"
fail() { echo "FAIL: $*" >&2; tail -n 5 "$work"/run/logs/*.log >&2 || true; exit 1; }
wait_for() {  # seconds, command...
  local end=$((SECONDS + $1)); shift
  until "$@"; do [ $SECONDS -lt $end ] || return 1; sleep 0.3; done
}
run="launch-sup-$$"
"$root/deploy/launch-local.sh" --out "$work/run" --actors 1 --run-id "$run" \
  --config "$root/configs/fast_pp_easy.pbtxt" --iterations 250 >"$work/launch.out" 2>"$work/launch.err" &
launch=$!
trap 'kill -TERM $launch 2>/dev/null || true; wait $launch 2>/dev/null || true' EXIT
role_pid() { pgrep -f -- "$bin $1 .*--run-id $run" | head -n 1; }
iteration() { tail -n 1 "$work/run/metrics.csv" 2>/dev/null | cut -d, -f1; }
at_least() { local i; i="$(iteration)"; [[ "$i" =~ ^[0-9]+$ ]] && [ "$i" -ge "$1" ]; }

wait_for 120 at_least 10 || fail "the run did not reach iteration 10"
actor="$(role_pid actor)"; [ -n "$actor" ] || fail "no actor process"
kill -9 "$actor"
wait_for 60 grep -q "actor-0: killed by signal 9; restart 1/5" "$work/launch.err" || fail "the actor was not restarted"
echo "ok   actor $actor killed with SIGKILL: restarted"
before="$(iteration)"
wait_for 120 at_least $((before + 5)) || fail "no progress after the actor's restart"
learner="$(role_pid learner)"; [ -n "$learner" ] || fail "no learner process"
kill -9 "$learner"
wait_for 60 grep -q "learner: killed by signal 9; restart 1/5" "$work/launch.err" || fail "the learner was not restarted"
wait_for 60 bash -c "pgrep -f -- '$bin learner .*--run-id $run.*--resume' >/dev/null" || fail "the learner was not restarted with --resume"
echo "ok   learner $learner killed with SIGKILL: restarted with --resume"
wait "$launch" && rc=0 || rc=$?
trap - EXIT
[ "$rc" = 0 ] || fail "launch-local.sh exited $rc: $(tail -n 3 "$work/launch.err")"
[ "$(iteration)" = 250 ] || fail "metrics.csv ends at iteration $(iteration), not 250"
grep -q "the learner is done" "$work/launch.out" || fail "launch-local did not see the learner done"
echo "launch_supervise_test: passed (the run reached iteration 250 through two kill -9)"
