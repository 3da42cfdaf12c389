#!/usr/bin/env bash
# DDS Security of a run, end to end on loopback (docs/security.md, issue 15 §1):
#   tests/security/secure_run_test.sh MIXTURE_BIN OUT
#  1. deploy/secure-run.sh makes the run's CA, identities, governance and permissions (and
#     refuses to overwrite them without --force); key files are 0600, documents verify.
#  2. Without security the threat is real: an unauthenticated outsider (tests/security/outsider.c,
#     built here with idlc + gcc) reads a plain run's samples (the weights among them) from
#     partition mixture.*. The roles' defence in depth (docs/security.md, "Without security")
#     refuses its forged all-zero weights (layout copied; another writer than the learner's
#     pinned one): eval and the actor log the refusal and nothing forged is evaluated. Its
#     forged Control STOP still stops every role: these roles were started by hand and had no
#     command yet, so the outsider's writer is the first and wins the pin (no authentication).
#  3. A secured run, every role started by hand with its own identity: learner, eval and actor 0
#     with `--secure OUT/certs`, actor 1 through deploy/launch-actors.sh --secure, the replay
#     with the hand-built CYCLONEDDS_URI=deploy/cyclonedds.xml,OUT/certs/replay.xml. A role
#     given a --secure DIR without its identity is refused with one line naming the file, and
#     the launch scripts refuse the multi-host profile without --secure. While it trains: the
#     unauthenticated outsider reads 0 samples and none of its writers match; an outsider
#     with a valid identity whose permissions only allow reading Metrics (observer) reads Metrics, but every other topic and every writer is refused; an outsider
#     with another CA's orchestrator identity matches nothing. The run's metrics (mixture top
#     --secure, the observer identity) show no forged version adopted and the run goes on. The
#     orchestrator identity then stops it with Control STOP; every role exits 0, and the final
#     protocol on OUT/run/best (mixture eval) gives a finite steps-to-win.
#  4. `mixture train --secure DIR` (every child with its own role identity, checked in each
#     child's environment) finishes with summary.json and a finite steps-to-win, while an
#     unauthenticated outsider gets nothing; --secure on a directory without certificates is
#     refused with one line, and so is `top --secure` with the certificates of another run.
# Every wait is bounded; every child is stopped on exit. Exit 0 when every check passed.
# SECURE_TEST_ITERATIONS (default 6) sets the iterations of both runs.
set -euo pipefail

[ $# -eq 2 ] || { echo "usage: $0 MIXTURE_BIN OUT" >&2; exit 2; }
BIN="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
OUT="$2"
[ -x "$BIN" ] || { echo "secure_run_test: $1 is not an executable" >&2; exit 2; }
SRC="$(cd "$(dirname "$0")/../.." && pwd)"
ITER="${SECURE_TEST_ITERATIONS:-6}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
BASE="file://$SRC/deploy/cyclonedds.xml"
export CYCLONEDDS_URI="$BASE"
RID="sec-$$"
# A domain of its own, so that no other run on this host (domain 0) is seen or disturbed.
DOMAIN="${SECURE_TEST_DOMAIN:-$((100 + $$ % 100))}"

pids=()
cleanup() {
  local p
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 1
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
trap 'exit 130' INT TERM

failures=0
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
check() {  # description, command...
  local what="$1"; shift
  if "$@"; then pass "$what"; else fail "$what"; fi
}
field() { sed -n "s/.*outsider: summary.* $2=\([0-9]*\).*/\1/p" "$1" | tail -1; }
wait_for() {  # seconds, command...: polls every 0.5 s
  local deadline=$((SECONDS + $1)); shift
  until "$@"; do
    [ "$SECONDS" -lt "$deadline" ] || return 1
    sleep 0.5
  done
}
alive() { kill -0 "$1" 2>/dev/null; }
gone() { ! kill -0 "$1" 2>/dev/null; }
role_uri() { echo "$BASE,file://$1/$2.xml"; }

# ---- 0. the outsider, from the run's IDL ----
mkdir -p "$OUT/idl"
idlc -x final -o "$OUT/idl" "$SRC/idl/mixture.idl"
gcc -O1 -Wall -Wextra -I"$OUT/idl" "$SRC/tests/security/outsider.c" "$OUT/idl/mixture.c" -lddsc \
  -o "$OUT/outsider"
OUTSIDER="$OUT/outsider"

# ---- 1. certificates ----
CERTS="$OUT/certs"
rm -rf "$CERTS" "$OUT/rogue" "$OUT/certs-all"
"$SRC/deploy/secure-run.sh" "$CERTS" --run-id "$RID" --domain "$DOMAIN"
check "secure-run refuses an existing DIR without --force" \
  bash -c "! '$SRC/deploy/secure-run.sh' '$CERTS' --run-id '$RID' --domain '$DOMAIN' 2>'$OUT/refuse.txt'"
check "  ... with one line naming the DIR" grep -q "already holds security material" "$OUT/refuse.txt"
keys_ok=1
for r in learner actor replay eval orchestrator observer; do
  [ "$(stat -c %a "$CERTS/$r.key")" = 600 ] || keys_ok=0
  [ -f "$CERTS/$r.pem" ] || keys_ok=0
done
[ "$(stat -c %a "$CERTS.ca/ca.key")" = 600 ] || keys_ok=0
[ -f "$CERTS/ca.pem" ] || keys_ok=0
check "every key file is mode 0600" [ "$keys_ok" = 1 ]
check "the CA's key is outside DIR (DIR.ca/ca.key), DIR and DIR.ca are mode 0700" \
  bash -c "[ ! -e '$CERTS/ca.key' ] && [ \$(stat -c %a '$CERTS') = 700 ] && [ \$(stat -c %a '$CERTS.ca') = 700 ]"
check "secure-run.sh without --run-id (or --any-run) is refused with one line" \
  bash -c "! '$SRC/deploy/secure-run.sh' '$OUT/no-run-id' 2>'$OUT/no-run-id.txt' && grep -q -- '--run-id ID is required' '$OUT/no-run-id.txt' && [ \$(wc -l < '$OUT/no-run-id.txt') = 1 ] && [ ! -e '$OUT/no-run-id' ]"
docs_ok=1
for d in governance permissions-learner permissions-actor permissions-replay permissions-eval \
         permissions-orchestrator permissions-observer; do
  openssl smime -verify -text -in "$CERTS/$d.p7s" -CAfile "$CERTS/ca.pem" >/dev/null 2>&1 || docs_ok=0
done
check "governance and permissions verify against the CA" [ "$docs_ok" = 1 ]
"$SRC/deploy/secure-run.sh" "$OUT/rogue" --run-id "$RID" --domain "$DOMAIN" --roles "orchestrator learner" >/dev/null

# ---- 2. without security: the outsider reads a plain run, forges its weights and stops it ----
PLAIN="$OUT/plain"
rm -rf "$PLAIN"
"$BIN" train --prepare --out "$PLAIN" --preset pp_easy --method mixture --iterations 1000 \
  --run-id "plain-$RID" --quiet >/dev/null
mkdir -p "$PLAIN/logs"
declare -A plain_pid
start_plain() {  # name, mixture args...
  local name="$1"; shift
  "$BIN" "$@" --run-id "plain-$RID" --domain "$DOMAIN" >"$PLAIN/logs/$name.log" 2>&1 &
  plain_pid[$name]=$!
  pids+=("$!")
}
start_plain replay replay --config "$PLAIN/config.pbtxt" --demos "$PLAIN/demos.demo"
start_plain learner learner --dir "$PLAIN"
start_plain eval eval --dir "$PLAIN"
start_plain actor-0 actor --config "$PLAIN/config.pbtxt" --id 0 --envs 8
wait_for 120 grep -q "first weights" "$PLAIN/logs/actor-0.log" || true
timeout 60 "$OUTSIDER" --domain "$DOMAIN" --run-id "plain-$RID" --seconds 3 --match-seconds 5 --hold-seconds 3 \
  --write PolicyWeights,Trajectory >"$OUT/outsider-plain.txt" 2>&1 || true
cat "$OUT/outsider-plain.txt"
check "no security: the outsider reads the run's samples" [ "$(field "$OUT/outsider-plain.txt" read)" -gt 0 ]
check "no security: ... the policy itself among them" grep -Eq "read mixture_PolicyWeights: [1-9]" "$OUT/outsider-plain.txt"
check "no security: the outsider's writers match the run's readers" [ "$(field "$OUT/outsider-plain.txt" matched)" -gt 0 ]
check "no security: eval refuses the forged all-zero weights (not the learner's writer)" \
  wait_for 30 grep -q "eval: refused PolicyWeights" "$PLAIN/logs/eval.log"
check "no security: ... and so does the actor" wait_for 15 grep -q "refused PolicyWeights" "$PLAIN/logs/actor-0.log"
check "no security: nothing forged is evaluated" bash -c "! grep -q 'eval: version 1000000000000000' '$PLAIN/logs/eval.log'"
echo "  (plain run's best/ now holds policy $(sed -n 's/^policy_version: //p' "$PLAIN/best/manifest.pbtxt" 2>/dev/null)" \
     "$(grep -c '^1000000000000000,' "$PLAIN/evals.csv" 2>/dev/null) forged evaluation(s) in evals.csv)"
timeout 60 "$OUTSIDER" --domain "$DOMAIN" --run-id "plain-$RID" --no-read --write Control --readers 4 \
  --match-seconds 10 --hold-seconds 2 >"$OUT/outsider-plain-stop.txt" 2>&1 || true
cat "$OUT/outsider-plain-stop.txt"
plain_gone() { local n; for n in "${!plain_pid[@]}"; do alive "${plain_pid[$n]}" && return 1; done; return 0; }
check "no security: the outsider's Control STOP, the first command these roles see, stops every role" \
  wait_for 30 plain_gone

# ---- 3. a secured run, every role with its own identity ----
RUN="$OUT/run"
rm -rf "$RUN"
"$BIN" train --prepare --out "$RUN" --preset pp_easy --method mixture --iterations "$ITER" \
  --run-id "$RID" --quiet >/dev/null
mkdir -p "$RUN/logs"
declare -A role_pid
start_role() {  # log name, mixture args... (--secure: the command's own role identity)
  local name="$1"; shift
  "$BIN" "$@" --run-id "$RID" --domain "$DOMAIN" --secure "$CERTS" >"$RUN/logs/$name.log" 2>&1 &
  role_pid[$name]=$!
  pids+=("$!")
}
rm -rf "$OUT/certs-partial" && mkdir -p "$OUT/certs-partial"
cp "$CERTS/ca.pem" "$CERTS/governance.p7s" "$CERTS/run.txt" "$OUT/certs-partial/"
check "learner --secure on a directory without the learner identity is refused with one line naming the file" \
  bash -c "! '$BIN' learner --run-id '$RID' --domain '$DOMAIN' --dir '$RUN' --secure '$OUT/certs-partial' 2>'$OUT/partial.txt' && grep -q '$OUT/certs-partial/learner.pem: missing' '$OUT/partial.txt' && [ \$(wc -l < '$OUT/partial.txt') = 1 ]"
export MIXTURE_BUILD="$(dirname "$(dirname "$BIN")")"
launch_actors=("$SRC/deploy/launch-actors.sh" --run-id "$RID" --config "$RUN/config.pbtxt" --actors 1 --first-id 1 --envs 8 --logs "$RUN/logs")
check "launch-actors refuses the multi-host profile without --secure, with one line" \
  bash -c "! CYCLONEDDS_URI='file://$SRC/deploy/cyclonedds-multihost.xml' MIXTURE_SECURE_DIR= MIXTURE_DDS_INSECURE= timeout 20 ${launch_actors[*]} 2>'$OUT/multihost-refused.txt' && grep -q 'secured by default' '$OUT/multihost-refused.txt' && [ \$(wc -l < '$OUT/multihost-refused.txt') = 1 ]"
check "launch-actors --iface/--peers refuses without --secure or --insecure" \
  bash -c "! MIXTURE_SECURE_DIR= timeout 20 ${launch_actors[*]} --iface lo --peers 127.0.0.1 2>'$OUT/multihost-refused2.txt' && grep -q 'secured by default' '$OUT/multihost-refused2.txt'"
t_start=$SECONDS
CYCLONEDDS_URI="$(role_uri "$CERTS" replay)" "$BIN" replay --config "$RUN/config.pbtxt" --demos "$RUN/demos.demo" \
  --run-id "$RID" --domain "$DOMAIN" >"$RUN/logs/replay.log" 2>&1 &
role_pid[replay]=$!
pids+=("$!")
start_role learner learner --dir "$RUN"
start_role eval eval --dir "$RUN"
start_role actor-0 actor --config "$RUN/config.pbtxt" --id 0 --envs 8
# actor 1 through the launch script (loopback profile; the domain comes from certs/run.txt)
"${launch_actors[@]}" --secure "$CERTS" >"$RUN/logs/launch-actors.log" 2>&1 &
role_pid[actor-1]=$!
pids+=("$!")
check "secured run: actor 0 gets the learner's weights" \
  wait_for 120 grep -q "first weights" "$RUN/logs/actor-0.log"

# (c) the unauthenticated outsider, while the run trains
timeout 90 "$OUTSIDER" --domain "$DOMAIN" --run-id "$RID" --seconds 5 --match-seconds 4 --hold-seconds 2 --expect-isolated \
  >"$OUT/outsider-none.txt" 2>&1 && rc=0 || rc=$?
cat "$OUT/outsider-none.txt"
check "secured run: the unauthenticated outsider reads 0 samples and matches no reader (exit $rc)" [ "$rc" = 0 ]
# a valid identity whose permissions only allow reading Metrics
timeout 90 "$OUTSIDER" --domain "$DOMAIN" --run-id "$RID" --listen "mixture.$RID" --seconds 3 --match-seconds 2 \
  --hold-seconds 0 --security "$CERTS/observer.xml" >"$OUT/outsider-observer.txt" 2>&1 || true
cat "$OUT/outsider-observer.txt"
check "observer identity: reads the run's Metrics" grep -Eq "read mixture_Metrics: [1-9][0-9]* samples" "$OUT/outsider-observer.txt"
check "observer identity: the 6 other topics are refused (no reader, no writer)" \
  [ "$(field "$OUT/outsider-observer.txt" refused_topics)" = 6 ]
check "observer identity: none of its writers matched" [ "$(field "$OUT/outsider-observer.txt" matched)" = 0 ]
# another CA's orchestrator identity: valid documents, wrong trust anchor
timeout 90 "$OUTSIDER" --domain "$DOMAIN" --run-id "$RID" --listen "mixture.$RID" --seconds 3 --match-seconds 4 \
  --hold-seconds 0 --write Control --security "$OUT/rogue/orchestrator.xml" >"$OUT/outsider-rogue.txt" 2>&1 || true
grep -v "handshake reply failed\|not allowed" "$OUT/outsider-rogue.txt" || true
echo "  (Cyclone logged $(grep -c "handshake reply failed" "$OUT/outsider-rogue.txt" || true) refused handshakes, e.g.:"
echo "   $(grep -m 1 "handshake reply failed" "$OUT/outsider-rogue.txt" | cut -c 1-200 || true))"
check "another CA's orchestrator identity: reads nothing" [ "$(field "$OUT/outsider-rogue.txt" read)" = 0 ]
check "another CA's orchestrator identity: its STOP matches no reader" [ "$(field "$OUT/outsider-rogue.txt" matched)" = 0 ]
# the run's own metrics: nothing forged adopted, every role alive
timeout 30 "$BIN" top --run-id "$RID" --domain "$DOMAIN" --secure "$CERTS" --once --json --wait 3 \
  >"$OUT/top.json" 2>"$OUT/top.err" || true
echo "top: $(head -c 600 "$OUT/top.json")"
check "mixture top --secure (observer identity) sees the run's processes" grep -q '"learner/0"' "$OUT/top.json"
check "  ... the actor started by launch-actors.sh --secure among them" grep -q '"actor/1"' "$OUT/top.json"
check "no process reports the forged version 1000000000000000" \
  bash -c "! grep -q '1e+15\|1000000000000000' '$OUT/top.json' '$RUN'/logs/*.log"
check "the replay never heard of the forged actor 4242" bash -c "! grep -q 4242 '$RUN/logs/replay.log'"
all_alive=1
for name in "${!role_pid[@]}"; do alive "${role_pid[$name]}" || { all_alive=0; echo "  $name exited early"; }; done
check "the forged STOPs stopped no role" [ "$all_alive" = 1 ]

# the run finishes: learner done, the last version evaluated
last_eval_is_final() { [ -f "$RUN/evals.csv" ] && awk -F, -v n="$ITER" 'NR > 1 && $2 == n { f = 1 } END { exit !f }' "$RUN/evals.csv"; }
check "secured run: the learner finishes $ITER iterations" wait_for 600 grep -q "done at iteration $ITER" "$RUN/logs/learner.log"
check "secured run: eval evaluates the final version" wait_for 300 last_eval_is_final
t_trained=$((SECONDS - t_start))
timeout 60 "$OUTSIDER" --domain "$DOMAIN" --run-id "$RID" --no-read --write Control --readers 5 --match-seconds 20 --hold-seconds 3 \
  --security "$CERTS/orchestrator.xml" >"$OUT/orchestrator-stop.txt" 2>&1 || true
cat "$OUT/orchestrator-stop.txt"
check "orchestrator identity: its Control STOP matches the 5 roles' readers" \
  grep -q "write mixture_Control: matched 5 readers" "$OUT/orchestrator-stop.txt"
all_gone() { local n; for n in "${!role_pid[@]}"; do alive "${role_pid[$n]}" && return 1; done; return 0; }
check "every role stops on the orchestrator's STOP" wait_for 60 all_gone
codes_ok=1
for name in "${!role_pid[@]}"; do
  if alive "${role_pid[$name]}"; then codes_ok=0; continue; fi
  wait "${role_pid[$name]}" && code=0 || code=$?
  [ "$code" = 0 ] || { codes_ok=0; echo "  $name exited with $code: $(tail -n 1 "$RUN/logs/$name.log")"; }
done
check "every role exits 0" [ "$codes_ok" = 1 ]
"$BIN" eval --checkpoint "$RUN/best" --json --repeats 3 >"$RUN/final_eval.json" 2>"$RUN/final_eval.err" || true
echo "final protocol (3 x 100 episodes): $(cat "$RUN/final_eval.json")"
finite() { grep -Eq "\"$2\": [0-9]+(\.[0-9]+)?[,}]" "$1"; }
check "secured run: the final protocol gives a finite steps-to-win" finite "$RUN/final_eval.json" steps_to_win_mean
echo "secured run (hand-launched roles): $t_trained s from the start to the final evaluation"

# ---- 4. mixture train --secure: every child with its own role identity ----
check "train --secure on a directory without certificates is refused with one line naming the file" \
  bash -c "! '$BIN' train --preset pp_easy --method mixture --out '$OUT/nocerts-run' --secure '$OUT/nocerts' 2>'$OUT/nocerts.txt' && grep -q 'nocerts' '$OUT/nocerts.txt' && [ \$(wc -l < '$OUT/nocerts.txt') = 1 ]"
rm -rf "$OUT/certs-train" "$OUT/nocerts-run"
"$SRC/deploy/secure-run.sh" "$OUT/certs-train" --run-id "train-$RID" --domain "$DOMAIN" >/dev/null
check "top --secure with another run's certificates is refused with one line naming run.txt" \
  bash -c "! '$BIN' top --run-id '$RID' --domain '$DOMAIN' --secure '$OUT/certs-train' --once 2>'$OUT/othercerts.txt' && grep -q 'certs-train/run.txt' '$OUT/othercerts.txt' && [ \$(wc -l < '$OUT/othercerts.txt') = 1 ]"
TRAIN="$OUT/train"
rm -rf "$TRAIN"
printf 'final_repeats: 3\n' >"$OUT/train.pbtxt"
t0=$SECONDS
timeout 900 "$BIN" train --preset pp_easy --method mixture --secure "$OUT/certs-train" \
  --iterations "$ITER" --config "$OUT/train.pbtxt" --actors 2 --out "$TRAIN" --run-id "train-$RID" --domain "$DOMAIN" --quiet \
  >"$OUT/train.txt" 2>&1 &
train_pid=$!
pids+=("$train_pid")
# A compromised actor host (issue 30 §1): the actor's own identity forges Metrics claiming the
# learner is done at iteration 999, from the run's start until it ends.
timeout 120 "$OUTSIDER" --domain "$DOMAIN" --run-id "train-$RID" --no-read --write Metrics --match-seconds 60 \
  --hold-seconds 60 --security "$OUT/certs-train/actor.xml" >"$OUT/outsider-actor-metrics.txt" 2>&1 &
forger_pid=$!
pids+=("$forger_pid")
wait_for 120 bash -c "grep -qs 'first weights' '$TRAIN/logs/actor-0.log'" || true
# Each child's CYCLONEDDS_URI names its own role's fragment (learner.xml, actor.xml, ...).
roles_ok=1
for role in replay learner actor eval; do
  pid="$(pgrep -f -- "$BIN $role .*train-$RID" | head -n 1 || true)"
  if [ -z "$pid" ] || ! tr '\0' '\n' < "/proc/$pid/environ" | grep -q "^CYCLONEDDS_URI=.*certs-train/$role.xml"; then
    echo "  $role (pid ${pid:-none}) does not run with certs-train/$role.xml"; roles_ok=0
  fi
done
check "train --secure: replay, learner, actor and eval each join with their own identity" [ "$roles_ok" = 1 ]
timeout 90 "$OUTSIDER" --domain "$DOMAIN" --run-id "train-$RID" --seconds 4 --match-seconds 3 --hold-seconds 1 --expect-isolated \
  >"$OUT/outsider-train.txt" 2>&1 && rc=0 || rc=$?
cat "$OUT/outsider-train.txt"
check "train --secure: the unauthenticated outsider gets nothing (exit $rc)" [ "$rc" = 0 ]
wait "$train_pid" && rc=0 || rc=$?
kill "$forger_pid" 2>/dev/null || true
wait "$forger_pid" 2>/dev/null || true
cat "$OUT/outsider-actor-metrics.txt"
echo "train: $(tail -n 2 "$OUT/train.txt")"
check "train --secure exits 0 (exit $rc)" [ "$rc" = 0 ]
check "train --secure: the actor identity's forged Metrics reached train's reader" \
  grep -Eq "write mixture_Metrics: matched [1-9]" "$OUT/outsider-actor-metrics.txt"
check "train --secure: ... and were refused, counted" grep -q "refused a Metrics sample for '" "$OUT/train.txt"
check "train --secure: the summary is the run's own ($ITER iterations, not 999)" \
  grep -q "\"iterations\": $ITER," "$TRAIN/summary.json"
check "train --secure writes summary.json with a finite steps-to-win" \
  finite "$TRAIN/summary.json" steps_to_win_mean
echo "train under security: $((SECONDS - t0)) s"

echo "secure_run_test: $failures failure(s); outputs in $OUT"
[ "$failures" = 0 ]
