#!/usr/bin/env bash
# Starts every role of one run on this host as separate processes, logs per process in
# OUT/logs/, and stops them all when the learner is done or on Ctrl-C.
#   deploy/launch-local.sh --out DIR [--actors K] [--envs E] [--run-id ID] [--domain D]
#                          [--max-policy-lag L] [train flags: --preset P --method M --config F
#                          --iterations N --seed S] [--secure SDIR | --insecure]
#                          [--iface IFACE --peers A,B,...] [--max-restarts N]
# Every role is supervised (deploy/env.sh mixture_supervise): one killed by a signal (kill -9,
# the OOM killer) is restarted up to N times (default 5), back-off doubling from 1 s; the
# learner resumes from OUT/state. A role that exits with a status stops the run.
# --actors 0 starts replay, learner and eval only (actors join from other hosts:
# deploy/launch-actors.sh, docs/scaling.md). Unlike `mixture train`, nothing is evaluated
# at the end: run `mixture eval --checkpoint OUT/best` for the final protocol.
# --secure SDIR (deploy/secure-run.sh; default $MIXTURE_SECURE_DIR): every role joins with its
# own identity (--secure on each role; the script's progress check is `mixture top`, role
# observer); the run id and domain default to SDIR/run.txt's. --iface/--peers: the multi-host
# profile (deploy/multihost.sh), which is refused without --secure unless --insecure.
set -euo pipefail
source "$(dirname "$0")/env.sh"
bin="$MIXTURE_BUILD/bin/mixture"
[ -x "$bin" ] || { echo "launch-local: build first (deploy/test.sh)" >&2; exit 1; }
out="" actors=2 envs=0 run_id="" domain="" lag=0 train_args=() secure="" insecure=0 iface="" peers=""
max_restarts=5
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --actors) actors="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --run-id) run_id="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --max-policy-lag) lag="$2"; shift 2 ;;
    --preset|--method|--config|--iterations|--seed) train_args+=("$1" "$2"); shift 2 ;;
    --secure) secure="$2"; shift 2 ;;
    --insecure) insecure=1; shift ;;
    --max-restarts) max_restarts="$2"; shift 2 ;;
    --iface) iface="$2"; shift 2 ;;
    --peers) peers="$2"; shift 2 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "launch-local: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || { echo "launch-local: --out DIR is required" >&2; exit 2; }
[[ "$actors" =~ ^[0-9]+$ ]] || { echo "launch-local: --actors must be a number" >&2; exit 2; }
[[ "$max_restarts" =~ ^[0-9]+$ ]] || { echo "launch-local: --max-restarts must be a number" >&2; exit 2; }
mixture_launch_security launch-local "$iface" "$peers" "$secure" "$insecure" || exit 2
secure="$mixture_secure_dir"
secure_args=()
if [ -n "$secure" ]; then
  [ -f "$secure/run.txt" ] || { echo "launch-local: $secure/run.txt: missing (make SDIR with deploy/secure-run.sh)" >&2; exit 2; }
  secure_args=(--secure "$secure")
  granted="$(mixture_run_field "$secure" run_id)"
  [ -n "$run_id" ] || [ "$granted" = "*" ] || run_id="$granted"
  [ -n "$domain" ] || domain="$(mixture_run_field "$secure" domain)"
fi
domain="${domain:--1}"
ids=()
[ -n "$run_id" ] && ids=(--run-id "$run_id")
run_id=$("$bin" train --prepare --out "$out" "${ids[@]}" "${train_args[@]}" --quiet)
cfg="$out/config.pbtxt"
demos=$(ls "$out"/demos*.demo 2>/dev/null | head -1 || true)
mkdir -p "$out/logs"
pids=()
start() {  # name, args...: the role under mixture_supervise (restarted after kill -9)
  local name="$1"; shift
  local resume_if=""
  [ "$name" = learner ] && resume_if="$out/state"
  : > "$out/logs/$name.log"
  mixture_supervise "$name" "$out/logs/$name.log" "$max_restarts" "$resume_if" \
    "$bin" "$@" --run-id "$run_id" --domain "$domain" "${secure_args[@]}" &
  pids+=($!)
  echo "$name $!" >> "$out/pids"
}
stop_all() {
  trap - INT TERM EXIT
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap stop_all INT TERM EXIT
: > "$out/pids"
start replay replay --config "$cfg" --max-policy-lag "$lag" ${demos:+--demos "$demos"}
start learner learner --dir "$out" --max-policy-lag "$lag"
start eval eval --dir "$out"
per_actor=$envs
for ((i = 0; i < actors; i++)); do
  if [ "$envs" -eq 0 ]; then start "actor-$i" actor --config "$cfg" --id "$i"
  else start "actor-$i" actor --config "$cfg" --id "$i" --envs "$per_actor"; fi
done
echo "launch-local: run $run_id: replay, learner, eval, $actors actor(s)${secure:+ (DDS Security: $secure)}; logs in $out/logs"
echo "launch-local: watch with: $bin top --run-id $run_id --domain $domain ${secure_args[*]}"
while true; do
  for p in "${pids[@]}"; do
    if ! kill -0 "$p" 2>/dev/null; then
      name="$(grep " $p\$" "$out/pids" | cut -d' ' -f1)"
      echo "launch-local: process $p ($name) exited: $(tail -n 1 "$out/logs/$name.log"); stopping the run" >&2
      exit 1
    fi
  done
  if ! snapshot="$("$bin" top --run-id "$run_id" --domain "$domain" "${secure_args[@]}" --once --json --wait 2 2>"$out/logs/top.err")"; then
    if grep -q -- "--secure" "$out/logs/top.err"; then
      echo "launch-local: the progress check (mixture top, role observer) failed: $(head -n 1 "$out/logs/top.err")" >&2
      exit 1
    fi
  fi
  if grep -o '"learner/0": *{[^}]*}' <<<"$snapshot" | grep -Eq '"done": *1(\.0*)?[,}]'; then
    echo "launch-local: the learner is done; stopping"
    exit 0
  fi
done
