# Sourced by the deploy scripts: the build folder, job count and the Cyclone DDS profile that
# pins every process to the loopback interface.
MIXTURE_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MIXTURE_BUILD="${MIXTURE_BUILD:-$MIXTURE_ROOT/build}"
MIXTURE_JOBS="${MIXTURE_JOBS:-$(nproc 2>/dev/null || echo 2)}"
export CYCLONEDDS_URI="${CYCLONEDDS_URI:-file://$MIXTURE_ROOT/deploy/cyclonedds.xml}"
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
# Paths relative to the checkout, so that fresh clones (CI) reuse the compiler cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$MIXTURE_ROOT}"

mixture_build() {
  cmake -S "$MIXTURE_ROOT" -B "$MIXTURE_BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$MIXTURE_BUILD" -j "$MIXTURE_JOBS" "$@"
}

# The first periodic evaluation of run directory $1 at or below $2 (Table 1's number): prints
# "ITERATION STEPS_TO_WIN WALL_SECONDS" (WALL_SECONDS: the learner's, from metrics.csv), or
# nothing when no evaluation got there. evals.csv: version, iteration, env_steps, steps-to-win.
mixture_first_eval_at_or_below() {
  local it
  it="$(awk -F, -v p="$2" 'NR > 1 && $4 + 0 <= p + 0 {print $2; exit}' "$1/evals.csv" 2>/dev/null)" || true
  [ -n "$it" ] || return 0
  printf '%s %s %s\n' "$it" \
    "$(awk -F, -v i="$it" 'NR > 1 && $2 == i {print $4 + 0; exit}' "$1/evals.csv")" \
    "$(awk -F, -v i="$it" 'NR > 1 && $1 == i {printf "%.1f", $3; exit}' "$1/metrics.csv")"
}

# Multi-host runs are secured by default (docs/security.md): a launch script ($1, its name)
# refuses under the multi-host profile (CYCLONEDDS_URI names cyclonedds-multihost.xml, see
# deploy/multihost.sh) without --secure DIR ($2) unless --insecure ($3 = 1, or
# MIXTURE_DDS_INSECURE=1 from `source deploy/multihost.sh ... --insecure`).
mixture_require_secure() {
  case "$CYCLONEDDS_URI" in *cyclonedds-multihost.xml*) ;; *) return 0 ;; esac
  [ -n "$2" ] || [ "$3" = 1 ] || [ "${MIXTURE_DDS_INSECURE:-}" = 1 ] && return 0
  echo "$1: multi-host runs are secured by default: give --secure DIR (deploy/secure-run.sh, docs/scaling.md), or --insecure to let anyone on the network read and steer the run" >&2
  return 1
}
# The security mode of a launch script ($1, its name) from its --iface ($2), --peers ($3),
# --secure ($4) and --insecure ($5 = 1): refuses both at once, takes $MIXTURE_SECURE_DIR when
# neither is given, switches to the multi-host profile when an interface or peers are given
# (deploy/multihost.sh), then mixture_require_secure. Sets mixture_secure_dir ("" = unsecured).
mixture_launch_security() {
  local name="$1" iface="$2" peers="$3" secure="$4" insecure="$5"
  if [ -n "$secure" ] && [ "$insecure" = 1 ]; then
    echo "$name: give --secure DIR or --insecure, not both" >&2
    return 1
  fi
  [ -z "$secure" ] && [ "$insecure" = 0 ] && secure="${MIXTURE_SECURE_DIR:-}"
  if [ -n "$iface$peers" ]; then
    set --  # multihost.sh runs itself when sourced with arguments
    source "$MIXTURE_ROOT/deploy/multihost.sh"
    local mode=()
    [ -n "$secure" ] && mode=(--secure "$secure")
    [ "$insecure" = 1 ] && mode=(--insecure)
    mixture_multihost "$iface" "$peers" "${mode[@]}" || return 1
  fi
  mixture_require_secure "$name" "$secure" "$insecure" || return 1
  mixture_secure_dir="$secure"
}
# A field of DIR/run.txt (written by deploy/secure-run.sh), empty when absent:
#   mixture_run_field DIR run_id|domain|partition
mixture_run_field() { sed -n "s/^$2 //p" "$1/run.txt" 2>/dev/null | head -n 1; }

# Supervision of a hand-started role (launch-local.sh, launch-actors.sh), as `mixture train`
# supervises its children: runs `CMD...` with its output appended to LOG and restarts it when a
# signal killed it (kill -9, the OOM killer, a crash) — at most MAX times, back-off doubling from
# 1 s — and returns its exit status otherwise (a status says why: bad input, a full disk).
# When the file RESUME_IF exists at a restart, --resume is appended (the learner's RUN/state).
# SIGTERM / SIGINT stop the role and the supervision.
#   mixture_supervise NAME LOG MAX RESUME_IF CMD...     (RESUME_IF "" = never)
mixture_supervise() {
  local name="$1" log="$2" max="$3" resume_if="$4"; shift 4
  local restarts=0 delay=1 rc=0 child=0 extra=()
  trap '[ "$child" -gt 0 ] && kill -TERM "$child" 2>/dev/null; wait "$child" 2>/dev/null; exit 143' TERM INT
  while true; do
    "$@" "${extra[@]}" >>"$log" 2>&1 &
    child=$!
    wait "$child" && rc=0 || rc=$?
    if [ "$rc" -le 128 ]; then return "$rc"; fi
    if [ "$restarts" -ge "$max" ]; then
      echo "$name: killed by signal $((rc - 128)); not restarted: $max restarts already" >&2
      return "$rc"
    fi
    restarts=$((restarts + 1))
    echo "$name: killed by signal $((rc - 128)); restart $restarts/$max in $delay s" >&2
    sleep "$delay"
    delay=$((delay * 2))
    if [ -n "$resume_if" ] && [ -e "$resume_if" ]; then
      case " $* ${extra[*]} " in *" --resume "*) ;; *) extra=(--resume) ;; esac
    fi
  done
}
