#!/usr/bin/env bash
# Two "hosts" on one machine: network namespaces A and B joined by a veth pair. Replay and
# learner run in A, an actor in B (deploy/launch-actors.sh), both with the multi-host Cyclone
# profile on the veth ends and unicast peers, and secured as multi-host runs are by default
# (docs/security.md): the run's certificates from deploy/secure-run.sh, every role with
# --secure DIR, metrics_wait with the observer identity. launch-actors.sh without --secure is
# refused first. Passes when the learner completes iterations on the actor's trajectories: the
# learner's `iteration` metric reaches 3 and the replay counts the actor live (metrics_wait, in
# A, blocks on the run's Metrics). Needs root and iproute2; exits 77 when they are missing (skip).
#   tests/run/netns_two_hosts.sh MIXTURE_BIN SOURCE_DIR WORK_DIR METRICS_WAIT_BIN
set -uo pipefail
bin="$1" src="$2" work="$3" metrics_wait="$4"
source "$src/tests/common/netns.sh"
tag=$$
a="mxa$tag" b="mxb$tag" va="mva$tag" vb="mvb$tag"
mixture_netns_pair "$a" "$b" "$va" "$vb" 10.231.7
set -e
rm -rf "$work" && mkdir -p "$work/logs"
run=$("$bin" train --prepare --preset pp_easy --method mixture --iterations 1000 --out "$work/run" --quiet --run-id "netns-$tag")
cfg="$work/run/config.pbtxt"
certs="$work/certs"
"$src/deploy/secure-run.sh" "$certs" --run-id "$run" >/dev/null
uri_a="file://$src/deploy/cyclonedds-multihost.xml,<Discovery><Peers><Peer address=\"10.231.7.1\"/><Peer address=\"10.231.7.2\"/></Peers></Discovery>"
ip netns exec "$a" env CYCLONEDDS_URI="$uri_a" MIXTURE_DDS_INTERFACE="$va" \
  "$bin" replay --run-id "$run" --config "$cfg" --demos "$work/run/demos.demo" --secure "$certs" > "$work/logs/replay.log" 2>&1 &
ip netns exec "$a" env CYCLONEDDS_URI="$uri_a" MIXTURE_DDS_INTERFACE="$va" \
  "$bin" learner --run-id "$run" --dir "$work/run" --secure "$certs" > "$work/logs/learner.log" 2>&1 &
# The actor host: the launch script sets up the multi-host profile itself, and refuses it
# without --secure (or --insecure).
actors=(env MIXTURE_BUILD="$(dirname "$(dirname "$bin")")" "$src/deploy/launch-actors.sh" --run-id "$run"
        --config "$cfg" --actors 1 --envs 8 --iface "$vb" --peers 10.231.7.1,10.231.7.2 --logs "$work/logs")
if ip netns exec "$b" timeout 20 "${actors[@]}" > "$work/logs/refused.log" 2>&1 ||
   ! grep -q "secured by default" "$work/logs/refused.log"; then
  echo "netns: launch-actors.sh --iface/--peers without --secure was not refused:"; cat "$work/logs/refused.log"
  exit 1
fi
ip netns exec "$b" "${actors[@]}" --secure "$certs" > "$work/logs/launch-actors.log" 2>&1 &
set +e
if ip netns exec "$a" env CYCLONEDDS_URI="$uri_a,file://$certs/observer.xml" MIXTURE_DDS_INTERFACE="$va" \
     "$metrics_wait" "$run" 120 learner/0 iteration 3 replay/0 live_actors 1 > "$work/logs/metrics_wait.log" 2>&1; then
  echo "netns: the learner in $a trained 3 iterations on trajectories from the actor in $b (DDS Security)"
  exit 0
fi
echo "netns: no training progress in 120 s"
for f in "$work"/logs/*.log; do echo "== $f"; tail -n 5 "$f"; done
exit 1
