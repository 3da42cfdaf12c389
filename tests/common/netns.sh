# Sourced by the network-namespace tests (tests/run/netns_two_hosts.sh,
# tests/study/tls_netns_test.sh): two "hosts", namespaces A and B joined by a veth pair with the
# addresses NET.1 (A) and NET.2 (B), loopback up in both; everything removed (and every process
# in them killed) on exit. Exits 77 (skip) when not root or without iproute2.
#   mixture_netns_pair A B VETH_A VETH_B NET      e.g. mixture_netns_pair mxa1 mxb1 mva1 mvb1 10.231.7
mixture_netns_pair() {
  local a="$1" b="$2" va="$3" vb="$4" net="$5"
  [ "$(id -u)" -eq 0 ] || { echo "netns: not root: skipped"; exit 77; }
  command -v ip >/dev/null || { echo "netns: no iproute2: skipped"; exit 77; }
  ip netns add "$a" 2>/dev/null || { echo "netns: cannot create network namespaces: skipped"; exit 77; }
  MIXTURE_NETNS=("$a" "$b")
  trap mixture_netns_cleanup EXIT
  ip netns add "$b" &&
    ip link add "$va" type veth peer name "$vb" &&
    ip link set "$va" netns "$a" && ip link set "$vb" netns "$b" &&
    ip -n "$a" addr add "$net.1/24" dev "$va" && ip -n "$b" addr add "$net.2/24" dev "$vb" &&
    ip -n "$a" link set lo up && ip -n "$b" link set lo up &&
    ip -n "$a" link set "$va" up && ip -n "$b" link set "$vb" up ||
    { echo "netns: cannot set up the veth pair"; exit 1; }
}
mixture_netns_cleanup() {
  local ns p
  for ns in "${MIXTURE_NETNS[@]}"; do
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -9 "$p" 2>/dev/null; done
  done
  for ns in "${MIXTURE_NETNS[@]}"; do ip netns del "$ns" 2>/dev/null; done
}
