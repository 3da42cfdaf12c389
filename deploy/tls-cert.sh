#!/usr/bin/env bash
# Makes a TLS certificate and key for `mixture study serve --tls-cert --tls-key` (docs/user-study.md,
# "Participants at other machines"): a self-signed ECDSA P-256 certificate naming every host the
# participants' browsers will use (IP addresses and DNS names), under umask 077.
#   deploy/tls-cert.sh DIR --host ADDR_OR_NAME [--host ...] [--days N] [--force]
# Writes DIR/study-tls.pem (the certificate: give it to the participants' machines to trust, or
# compare its SHA-256 fingerprint, printed here, with the one the browser shows) and
# DIR/study-tls.key (mode 0600, stays on the serving machine).
set -euo pipefail
die() { echo "tls-cert: $*" >&2; exit 2; }
dir="" hosts=() days=365 force=0
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --host) [ $# -ge 2 ] || die "--host needs a value"; hosts+=("$2"); shift 2 ;;
    --days) [ $# -ge 2 ] || die "--days needs a value"; days="$2"; shift 2 ;;
    --force) force=1; shift ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) [ -z "$dir" ] || die "one DIR only (got '$dir' and '$1')"; dir="$1"; shift ;;
  esac
done
[ -n "$dir" ] || die "DIR is required (see --help)"
[ ${#hosts[@]} -gt 0 ] || die "give at least one --host (the address or name participants open)"
[[ "$days" =~ ^[0-9]+$ ]] && [ "$days" -ge 1 ] || die "--days must be a number >= 1"
command -v openssl >/dev/null || die "openssl is not installed (apt-get install openssl)"
san=""
for h in "${hosts[@]}"; do
  [[ "$h" =~ ^[A-Za-z0-9.:-]+$ ]] || die "--host '$h' is not an address or a DNS name"
  if [[ "$h" =~ ^[0-9.]+$ || "$h" == *:* ]]; then san+="${san:+,}IP:$h"; else san+="${san:+,}DNS:$h"; fi
done
umask 077
mkdir -p "$dir"
if [ -e "$dir/study-tls.pem" ] && [ "$force" = 0 ]; then die "$dir/study-tls.pem exists (--force replaces it)"; fi
out="$(openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -sha256 -days "$days" \
  -keyout "$dir/study-tls.key" -out "$dir/study-tls.pem" -subj "/O=mixture/CN=${hosts[0]}" \
  -addext "subjectAltName=$san" -addext "basicConstraints=critical,CA:FALSE" \
  -addext "extendedKeyUsage=serverAuth" 2>&1)" || die "openssl req failed: $(printf '%s' "$out" | tail -n 1)"
chmod 0644 "$dir/study-tls.pem"
echo "tls-cert: $dir/study-tls.pem ($san), key $dir/study-tls.key"
openssl x509 -in "$dir/study-tls.pem" -noout -fingerprint -sha256
