#!/usr/bin/env bash
# Starts N actors on this host that join an existing run (docs/scaling.md), logs per process.
#   deploy/launch-actors.sh --run-id ID --config FILE --actors N [--first-id K] [--envs E]
#                           [--iface IFACE --peers A,B,...] [--logs DIR] [--domain D]
#                           [--secure DIR | --insecure] [--max-restarts N]
# --iface/--peers select the multi-host Cyclone profile (deploy/cyclonedds-multihost.xml) on
# that interface with those unicast peers; without them the loopback profile is used (or the
# one a `source deploy/multihost.sh` set). --secure DIR: every actor joins with the actor
# identity in DIR (mixture actor --secure; default $MIXTURE_SECURE_DIR); multi-host is refused
# without it unless --insecure. --domain defaults to DIR/run.txt's with --secure.
# Actor ids must be unique within the run: give each host its own --first-id. Each actor is
# supervised (deploy/env.sh mixture_supervise): killed by a signal (kill -9, the OOM killer) it
# is restarted up to N times (default 5), back-off doubling from 1 s.
set -euo pipefail
here="$(dirname "$0")"
source "$here/env.sh"
bin="$MIXTURE_BUILD/bin/mixture"
[ -x "$bin" ] || { echo "launch-actors: build first (deploy/test.sh)" >&2; exit 1; }
run_id="" config="" actors=1 first=0 envs=0 iface="" peers="" logs="" domain="" secure="" insecure=0
max_restarts=5
while [ $# -gt 0 ]; do
  case "$1" in
    --run-id) run_id="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --actors) actors="$2"; shift 2 ;;
    --first-id) first="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --iface) iface="$2"; shift 2 ;;
    --peers) peers="$2"; shift 2 ;;
    --logs) logs="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --secure) secure="$2"; shift 2 ;;
    --insecure) insecure=1; shift ;;
    --max-restarts) max_restarts="$2"; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "launch-actors: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$run_id" ] && [ -n "$config" ] || { echo "launch-actors: --run-id and --config are required" >&2; exit 2; }
[ -f "$config" ] || { echo "launch-actors: no config file $config" >&2; exit 2; }
[[ "$max_restarts" =~ ^[0-9]+$ ]] || { echo "launch-actors: --max-restarts must be a number" >&2; exit 2; }
mixture_launch_security launch-actors "$iface" "$peers" "$secure" "$insecure" || exit 2
secure="$mixture_secure_dir"
secure_args=()
if [ -n "$secure" ]; then
  secure_args=(--secure "$secure")
  [ -n "$domain" ] || domain="$(mixture_run_field "$secure" domain)"
fi
domain="${domain:--1}"
logs="${logs:-./actor-logs-$run_id}"
mkdir -p "$logs"
pids=()
trap 'for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait' INT TERM
for ((i = first; i < first + actors; i++)); do
  extra=()
  [ "$envs" -gt 0 ] && extra=(--envs "$envs")
  : > "$logs/actor-$i.log"
  mixture_supervise "actor-$i" "$logs/actor-$i.log" "$max_restarts" "" \
    "$bin" actor --run-id "$run_id" --domain "$domain" --config "$config" --id "$i" "${extra[@]}" \
    "${secure_args[@]}" &
  pids+=($!)
done
echo "launch-actors: $actors actor(s) (ids $first..$((first + actors - 1))) joined run $run_id${secure:+ (DDS Security: $secure)}; logs in $logs"
status=0
for p in "${pids[@]}"; do wait "$p" || status=1; done
exit $status
