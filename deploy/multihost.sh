# Sourced: points CYCLONEDDS_URI at the multi-host profile for interface $1 and the
# comma-separated peer addresses $2: every host of the run, this one included (processes on
# one host find each other through it: multicast is off).
#   source deploy/multihost.sh eth0 10.0.0.1,10.0.0.2
mixture_multihost() {
  local iface="$1" peers="$2" frag="" p
  [ -n "$iface" ] && [ -n "$peers" ] || { echo "multihost: usage: mixture_multihost IFACE PEER[,PEER...]" >&2; return 1; }
  ip link show "$iface" >/dev/null 2>&1 || { echo "multihost: no interface $iface on this host" >&2; return 1; }
  IFS=',' read -ra list <<< "$peers"
  for p in "${list[@]}"; do frag+="<Peer address=\"$p\"/>"; done
  export MIXTURE_DDS_INTERFACE="$iface"
  export CYCLONEDDS_URI="file://$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/cyclonedds-multihost.xml,<Discovery><Peers>$frag</Peers></Discovery>"
}
if [ $# -ge 2 ]; then mixture_multihost "$1" "$2"; fi
