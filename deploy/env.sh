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
