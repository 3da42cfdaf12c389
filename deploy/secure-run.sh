#!/usr/bin/env bash
# Creates the DDS Security material of one run in DIR (docs/security.md): a CA, one identity
# per role signed by it, the signed governance document, one signed permissions document per
# role and one Cyclone DDS fragment per role, DIR/<role>.xml, to append to CYCLONEDDS_URI:
#   mixture learner --secure DIR ...   (the same as, by hand:
#   CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds.xml,file://DIR/learner.xml" mixture learner ...)
#
#   deploy/secure-run.sh DIR --run-id ID|--any-run [--roles "learner actor replay eval orchestrator observer"]
#                        [--domain D] [--days N] [--protection ENCRYPT|SIGN] [--ca-dir CADIR] [--force]
#
# --run-id     the permissions cover only the partition mixture.ID (required, or --any-run)
# --any-run    the permissions cover every run (partition mixture.*): benchmarks, a lab's pool
# --ca-dir     where the CA's private key goes (default DIR.ca, mode 0700): outside DIR, which
#              is copied to the hosts that run roles
# --roles      the identities to create (default: the six above); also known: demos
#              (publish-demos, record --run-id), watch (watch --run-id) and all (every topic
#              both ways: `mixture bench ingest/weights`)
# --domain     the DDS domain id the governance and permissions cover (default 0, the domain
#              of the shipped profiles)
# --days       validity of the certificates and permissions (default 365)
# --protection rtps / discovery / liveliness protection (default ENCRYPT; SIGN only
#              authenticates the messages); topic data and metadata are always ENCRYPT
# --force      replace the material of an existing DIR
#
# Files (keys are mode 0600, made under umask 077; ca.pem, <role>.pem, <role>.key,
# governance.p7s, permissions-<role>.p7s and <role>.xml go to the host that runs a role):
#   CADIR/ca.key, ca.pem          the CA (ECDSA P-256): identity CA and permissions CA
#   <role>.key <role>.pem         the role's identity (subject CN=<role>,O=mixture)
#   governance.xml/.p7s           the domain rules, S/MIME signed by the CA
#   permissions-<role>.xml/.p7s   what the role may publish / subscribe, signed by the CA
#   <role>.xml                    the role's <Domain><Security> section for Cyclone DDS 0.10
#   run.txt                       run id, partition, domain, roles, protection
#
# Topics of a run (common/dds/dds.cc TopicName) and who writes / reads them (the roles' code:
# learner/learner_service.cc, actor/actor.cc, actor/eval_service.cc, replay/service.cc,
# run/orchestrator.cc (train), tools/cmd_top.cc, tools/cmd_publish_demos.cc, tools/cmd_record.cc, tools/cmd_watch.cc;
# every role's ControlWatcher reads Control, common/dds/runtime.cc):
#   mixture_PolicyWeights  written by learner                        read by actor, eval, replay, watch
#   mixture_Control        written by orchestrator (RUN, STOP)       read by learner, actor, replay, eval
#   mixture_Trajectory     written by actor                          read by replay
#   mixture_SampleBatch    written by replay                         read by learner
#   mixture_SampleRequest  written by learner                        read by replay, actor (a repeat renews its share)
#   mixture_Demonstration  written by demos (live demonstrations)    read by replay
#   mixture_Metrics        written by learner, actor, replay, eval   read by orchestrator, observer
#                          (the heartbeats: liveliness itself is DDS's, protected by the governance)
set -euo pipefail

PLUGIN_DIR="${MIXTURE_DDS_SECURITY_PLUGINS:-/usr/lib/x86_64-linux-gnu/libddsc0debian}"
ALL_TOPICS="PolicyWeights Control Trajectory SampleBatch SampleRequest Demonstration Metrics"

die() { echo "secure-run: $*" >&2; exit 2; }
usage() { sed -n '2,33p' "$0" | sed 's/^# \{0,1\}//'; }

# The topics a role publishes / subscribes (without the mixture_ prefix).
role_publishes() {
  case "$1" in
    learner) echo "PolicyWeights SampleRequest Metrics" ;;
    actor) echo "Trajectory Metrics" ;;
    replay) echo "SampleBatch Metrics" ;;
    eval) echo "Metrics" ;;
    orchestrator) echo "Control" ;;
    observer|watch) echo "" ;;
    demos) echo "Demonstration" ;;
    all) echo "$ALL_TOPICS" ;;
  esac
}
role_subscribes() {
  case "$1" in
    learner) echo "SampleBatch Control" ;;
    actor) echo "PolicyWeights SampleRequest Control" ;;
    replay) echo "Trajectory Demonstration SampleRequest Control PolicyWeights" ;;
    eval) echo "PolicyWeights Control" ;;
    orchestrator|observer) echo "Metrics" ;;
    watch) echo "PolicyWeights" ;;
    demos) echo "" ;;
    all) echo "$ALL_TOPICS" ;;
  esac
}
known_role() {
  case "$1" in learner|actor|replay|eval|orchestrator|observer|demos|watch|all) return 0 ;; esac
  return 1
}

dir="" run_id="" roles="learner actor replay eval orchestrator observer" domain=0 days=365
protection=ENCRYPT force=0 any_run=0 ca_dir=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --run-id) [ $# -ge 2 ] || die "--run-id needs a value"; run_id="$2"; shift 2 ;;
    --any-run) any_run=1; shift ;;
    --ca-dir) [ $# -ge 2 ] || die "--ca-dir needs a value"; ca_dir="$2"; shift 2 ;;
    --roles) [ $# -ge 2 ] || die "--roles needs a value"; roles="$2"; shift 2 ;;
    --domain) [ $# -ge 2 ] || die "--domain needs a value"; domain="$2"; shift 2 ;;
    --days) [ $# -ge 2 ] || die "--days needs a value"; days="$2"; shift 2 ;;
    --protection) [ $# -ge 2 ] || die "--protection needs a value"; protection="$2"; shift 2 ;;
    --force) force=1; shift ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) [ -z "$dir" ] || die "one DIR only (got '$dir' and '$1')"; dir="$1"; shift ;;
  esac
done
[ -n "$dir" ] || die "DIR is required (see --help)"
[ -n "$run_id" ] || [ "$any_run" = 1 ] ||
  die "--run-id ID is required: the permissions grant one run's partition (--any-run grants every run, mixture.*)"
[ -z "$run_id" ] || [ "$any_run" = 0 ] || die "give --run-id ID or --any-run, not both"
if [ -n "$run_id" ] && ! [[ "$run_id" =~ ^[A-Za-z0-9._-]{1,48}$ ]]; then
  die "--run-id '$run_id' must have 1-48 letters, digits, '-', '_', '.'"
fi
# 232: kMaxDomainId of common/dds/runtime.h
[[ "$domain" =~ ^[0-9]+$ ]] && [ "$domain" -le 232 ] || die "--domain must be a number 0-232"
[[ "$days" =~ ^[0-9]+$ ]] && [ "$days" -ge 1 ] || die "--days must be a number >= 1"
case "$protection" in ENCRYPT|SIGN) ;; *) die "--protection must be ENCRYPT or SIGN" ;; esac
[ -n "${roles// /}" ] || die "--roles must name at least one role"
for r in $roles; do known_role "$r" || die "unknown role '$r' (learner actor replay eval orchestrator observer demos watch all)"; done
command -v openssl >/dev/null || die "openssl is not installed (apt-get install openssl)"
for lib in auth ac crypto; do
  [ -f "$PLUGIN_DIR/libdds_security_$lib.so" ] ||
    die "no $PLUGIN_DIR/libdds_security_$lib.so (install libddsc0debian, or set MIXTURE_DDS_SECURITY_PLUGINS)"
done

umask 077  # before anything exists: the keys and the directories are the owner's only
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
ca_dir="${ca_dir:-$dir.ca}"
mkdir -p "$ca_dir"
ca_dir="$(cd "$ca_dir" && pwd)"
[ "$ca_dir" != "$dir" ] || die "--ca-dir must not be DIR itself (DIR goes to the hosts that run roles)"
# The paths go into XML text and into CYCLONEDDS_URI's comma-separated list.
[[ "$dir" != *[,\&\<\>\"\'\ ]* ]] || die "DIR '$dir' may not contain commas, spaces, quotes, '&', '<' or '>'"
if [ -e "$dir/ca.pem" ] || [ -e "$dir/governance.p7s" ]; then
  [ "$force" = 1 ] || die "$dir already holds security material (--force replaces it)"
fi
partition="mixture.${run_id:-*}"
work="$(mktemp -d "$dir/.secure-run.XXXXXX")"
trap 'rm -rf "$work"' EXIT

ssl() {  # openssl with its output kept for the error message
  local out
  if ! out="$(openssl "$@" 2>&1)"; then
    die "openssl $1 failed: $(printf '%s' "$out" | tail -n 1)"
  fi
}
newkey() { ssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1"; }

# ---- the CA ----
newkey "$work/ca.key"
ssl req -new -x509 -sha256 -days "$days" -key "$work/ca.key" -out "$work/ca.pem" \
  -subj "/O=mixture/CN=mixture run CA${run_id:+ $run_id}" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature"

# ---- one identity per role ----
cat > "$work/identity.ext" <<'EOF'
basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature,keyAgreement
subjectKeyIdentifier=hash
authorityKeyIdentifier=keyid
EOF
for r in $roles; do
  newkey "$work/$r.key"
  ssl req -new -sha256 -key "$work/$r.key" -out "$work/$r.csr" -subj "/O=mixture/CN=$r"
  ssl x509 -req -sha256 -days "$days" -in "$work/$r.csr" -CA "$work/ca.pem" -CAkey "$work/ca.key" \
    -set_serial "0x$(openssl rand -hex 12)" -extfile "$work/identity.ext" -out "$work/$r.pem"
  rm -f "$work/$r.csr"
done

# ---- governance: the domain's rules, the same for every participant ----
cat > "$work/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- mixture run governance (deploy/secure-run.sh): only authenticated participants whose
     permissions allow it join domain $domain; discovery, liveliness, every RTPS message and
     every topic's data and metadata are protected. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id>$domain</id>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>$protection</discovery_protection_kind>
      <liveliness_protection_kind>$protection</liveliness_protection_kind>
      <rtps_protection_kind>$protection</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
ssl smime -sign -text -in "$work/governance.xml" -out "$work/governance.p7s" \
  -signer "$work/ca.pem" -inkey "$work/ca.key"

# ---- permissions: one document per role ----
topics_xml() {  # indent, topics...
  local pad="$1" t; shift
  for t in "$@"; do printf '%s<topic>mixture_%s</topic>\n' "$pad" "$t"; done
}
criteria_xml() {  # publish|subscribe, topics (space-separated; empty: no element)
  local kind="$1" topics="$2"
  [ -n "$topics" ] || return 0
  printf '        <%s>\n          <topics>\n' "$kind"
  # shellcheck disable=SC2086
  topics_xml "            " $topics
  printf '          </topics>\n          <partitions>\n            <partition>%s</partition>\n' "$partition"
  printf '          </partitions>\n        </%s>\n' "$kind"
}
not_before="$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)"
not_after="$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)"
for r in $roles; do
  {
    cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- Permissions of the $r identity (deploy/secure-run.sh): partition $partition, domain $domain.
     publishes: $(role_publishes "$r")
     subscribes: $(role_subscribes "$r")
     Everything else is denied. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="mixture_$r">
      <subject_name>CN=$r,O=mixture</subject_name>
      <validity>
        <not_before>$not_before</not_before>
        <not_after>$not_after</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id>$domain</id>
        </domains>
EOF
    criteria_xml publish "$(role_publishes "$r")"
    criteria_xml subscribe "$(role_subscribes "$r")"
    cat <<EOF
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  } > "$work/permissions-$r.xml"
  ssl smime -sign -text -in "$work/permissions-$r.xml" -out "$work/permissions-$r.p7s" \
    -signer "$work/ca.pem" -inkey "$work/ca.key"
done

# ---- one Cyclone DDS fragment per role (element names: Cyclone DDS 0.10 configuration
#      reference, //CycloneDDS/Domain/Security) ----
for r in $roles; do
  cat > "$work/$r.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- DDS Security of the $r role (deploy/secure-run.sh); append to CYCLONEDDS_URI after
     deploy/cyclonedds.xml: CYCLONEDDS_URI="file://.../cyclonedds.xml,file://$dir/$r.xml" -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <Security>
      <Authentication>
        <Library path="$PLUGIN_DIR/libdds_security_auth.so" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file://$dir/ca.pem</IdentityCA>
        <IdentityCertificate>file://$dir/$r.pem</IdentityCertificate>
        <PrivateKey>file://$dir/$r.key</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="$PLUGIN_DIR/libdds_security_ac.so" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <Governance>file://$dir/governance.p7s</Governance>
        <PermissionsCA>file://$dir/ca.pem</PermissionsCA>
        <Permissions>file://$dir/permissions-$r.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="$PLUGIN_DIR/libdds_security_crypto.so" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
  </Domain>
</CycloneDDS>
EOF
done

cat > "$work/run.txt" <<EOF
run_id ${run_id:-*}
partition $partition
domain $domain
roles $roles
protection $protection
created $(date -u +%Y-%m-%dT%H:%M:%SZ)
EOF

# Keys stay 0600; certificates, signed documents and fragments are readable.
chmod 0600 "$work"/*.key
chmod 0644 "$work"/*.pem "$work"/*.p7s "$work"/*.xml "$work"/run.txt
rm -f "$work/identity.ext"
if [ "$force" = 1 ]; then  # no identity of an earlier call stays behind
  rm -f "$dir"/ca.key "$ca_dir"/ca.key "$dir"/ca.pem "$dir"/governance.* "$dir"/permissions-*.xml "$dir"/permissions-*.p7s
  for r in learner actor replay eval orchestrator observer demos watch all; do
    rm -f "$dir/$r.key" "$dir/$r.pem" "$dir/$r.xml"
  done
fi
mv -f "$work/ca.key" "$ca_dir/ca.key"
for f in "$work"/*; do mv -f "$f" "$dir/"; done
echo "secure-run: $dir: CA, governance ($protection) and identities for: $roles (partition $partition, domain $domain)"
