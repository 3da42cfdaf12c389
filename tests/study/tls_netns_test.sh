#!/usr/bin/env bash
# A participant at another machine (issue 30 §2): network namespaces A (the lab's serving
# machine) and B (a participant's) joined by a veth pair; `mixture study serve --bind` on A's
# address with --tls-cert/--tls-key (deploy/tls-cert.sh); from B, plain HTTP and an untrusted
# certificate are refused, and a participant (tests/study/tls_participant.mjs) joins over TLS with
# the code `mixture study codes` issued and finishes a round, which is stored. Needs root and
# iproute2; exits 77 when they are missing (skip).
#   tests/study/tls_netns_test.sh MIXTURE_BIN SOURCE_DIR WORK_DIR
set -uo pipefail
bin="$1" src="$2" work="$3"
command -v curl >/dev/null || { echo "tls_netns: no curl: skipped"; exit 77; }
source "$src/tests/common/netns.sh"
tag=$$
a="mxsa$tag" b="mxsb$tag"
mixture_netns_pair "$a" "$b" "msa$tag" "msb$tag" 10.231.8
fail() { echo "FAIL: $*"; tail -n 5 "$work/serve.log" 2>/dev/null; exit 1; }
rm -rf "$work" && mkdir -p "$work"
study="$work/study"
"$src/deploy/tls-cert.sh" "$work/tls" --host 10.231.8.1 >/dev/null || fail "tls-cert.sh"
[ "$(stat -c %a "$work/tls/study-tls.key")" = 600 ] || fail "the TLS key is not mode 0600"
code="$("$bin" study codes --dir "$study" --count 1 2>/dev/null | cut -f2)"
[[ "$code" =~ ^[a-z2-9]{4}-[a-z2-9]{4}$ ]] || fail "study codes printed no code ($code)"
url="https://10.231.8.1:8443/"
ip netns exec "$a" "$bin" study serve --protocol "$src/configs/study_test.pbtxt" --dir "$study" \
  --bind 10.231.8.1 --port 8443 --tls-cert "$work/tls/study-tls.pem" --tls-key "$work/tls/study-tls.key" \
  > "$work/serve.log" 2>&1 &
for i in $(seq 1 100); do
  ip netns exec "$b" curl -fsS --cacert "$work/tls/study-tls.pem" "${url}api/study" >/dev/null 2>&1 && break
  sleep 0.2
done
grep -q "study: serving https://10.231.8.1:8443/" "$work/serve.log" || fail "study serve did not print its https URL"
echo "ok   study serve listens over TLS on 10.231.8.1:8443 (namespace A)"
ip netns exec "$b" curl -sS --cacert "$work/tls/study-tls.pem" "${url}api/study" | grep -q '"join":"code"' ||
  fail "the participant's machine cannot read /api/study over TLS"
! ip netns exec "$b" curl -fsS -m 5 "http://10.231.8.1:8443/api/study" >/dev/null 2>&1 || fail "plain HTTP was answered"
echo "ok   plain HTTP to the TLS port gets no answer"
! ip netns exec "$b" curl -fsS -m 5 "${url}api/study" >/dev/null 2>&1 || fail "an untrusted certificate was accepted"
echo "ok   without the certificate the participant's client refuses the server (self-signed)"
ip netns exec "$b" env NODE_EXTRA_CA_CERTS="$work/tls/study-tls.pem" node "$src/tests/study/tls_participant.mjs" "$url" "$code" ||
  fail "the participant did not finish a round"
ls "$study/participants/p001/"*.demo >/dev/null 2>&1 || fail "no round stored for p001"
echo "tls_netns_test: passed (a participant in another namespace joined over TLS with a code and finished a round)"
