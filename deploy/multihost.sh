# Sourced: points CYCLONEDDS_URI at the multi-host profile for interface $1 and the
# comma-separated peer addresses $2: every host of the run, this one included (processes on
# one host find each other through it: multicast is off).
#   source deploy/multihost.sh IFACE PEER[,PEER...] (--secure DIR | --insecure)
#   source deploy/multihost.sh eth0 10.0.0.1,10.0.0.2 --secure /etc/mixture/sec/RUN
# Multi-host runs are secured by default (docs/security.md, docs/scaling.md): it refuses
# without --secure DIR (the run's certificates from deploy/secure-run.sh: ca.pem,
# governance.p7s and this host's roles' files) unless --insecure is given. --secure exports
# MIXTURE_SECURE_DIR=DIR (absolute): deploy/launch-local.sh and launch-actors.sh then pass
# --secure DIR to every role they start; give hand-started roles --secure "$MIXTURE_SECURE_DIR".
# --insecure exports MIXTURE_DDS_INSECURE=1 (the launch scripts then accept the profile).
mixture_multihost() {
  local iface="${1:-}" peers="${2:-}" secure="" insecure=0 frag="" p
  local usage="multihost: usage: mixture_multihost IFACE PEER[,PEER...] (--secure DIR | --insecure)"
  [ -n "$iface" ] && [ -n "$peers" ] || { echo "$usage" >&2; return 1; }
  shift 2
  while [ $# -gt 0 ]; do
    case "$1" in
      --secure) [ $# -ge 2 ] || { echo "$usage" >&2; return 1; }; secure="$2"; shift 2 ;;
      --insecure) insecure=1; shift ;;
      *) echo "multihost: unknown argument $1; $usage" >&2; return 1 ;;
    esac
  done
  if [ -n "$secure" ] && [ "$insecure" = 1 ]; then
    echo "multihost: give --secure DIR or --insecure, not both" >&2; return 1
  fi
  if [ -z "$secure" ] && [ "$insecure" = 0 ]; then
    echo "multihost: multi-host runs are secured by default: give --secure DIR (deploy/secure-run.sh, docs/scaling.md), or --insecure to let anyone on the network read and steer the run" >&2
    return 1
  fi
  if [ -n "$secure" ]; then
    for p in ca.pem governance.p7s; do
      [ -f "$secure/$p" ] || { echo "multihost: $secure/$p: missing (the run's certificates: deploy/secure-run.sh, docs/scaling.md)" >&2; return 1; }
    done
  fi
  ip link show "$iface" >/dev/null 2>&1 || { echo "multihost: no interface $iface on this host" >&2; return 1; }
  IFS=',' read -ra list <<< "$peers"
  for p in "${list[@]}"; do frag+="<Peer address=\"$p\"/>"; done
  export MIXTURE_DDS_INTERFACE="$iface"
  export CYCLONEDDS_URI="file://$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/cyclonedds-multihost.xml,<Discovery><Peers>$frag</Peers></Discovery>"
  if [ -n "$secure" ]; then
    MIXTURE_SECURE_DIR="$(cd "$secure" && pwd)"
    export MIXTURE_SECURE_DIR
    unset MIXTURE_DDS_INSECURE
  else
    unset MIXTURE_SECURE_DIR
    export MIXTURE_DDS_INSECURE=1
    echo "multihost: --insecure: no DDS Security; anyone who reaches this network can read and steer the run" >&2
  fi
}
if [ $# -ge 2 ]; then mixture_multihost "$@"; fi
