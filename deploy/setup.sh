#!/usr/bin/env bash
# Installs every Debian package mixture's build and tests need. Idempotent: installs only what
# is missing and says what it installs. Fails with one clear line when it cannot.
# --fuzz: also clang and libFuzzer, for deploy/fuzz.sh (not needed by the build or the tests).
set -euo pipefail

PACKAGES=(
  build-essential cmake ccache pkg-config
  cyclonedds-dev cyclonedds-tools
  libtorch-dev libopenblas0-pthread libopenblas-dev libxsmm-dev
  libeigen3-dev libprotobuf-dev protobuf-compiler
  libspdlog-dev libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev
  iproute2 gnuplot-nox openssl curl
  libcpp-httplib-dev nlohmann-json3-dev libboost-math-dev zlib1g-dev
  chromium nodejs
)
# Optional: `deploy/setup.sh --fuzz` also installs what deploy/fuzz.sh builds with (libFuzzer).
FUZZ_PACKAGES=(clang libfuzzer-14-dev)
if [ "${1:-}" = "--fuzz" ]; then PACKAGES+=("${FUZZ_PACKAGES[@]}"); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# The browser tests' driver (tests/ui/package.json, pinned by its package-lock.json).
install_node_modules() {
  local dir="$(cd "$(dirname "$0")/.." && pwd)/tests/ui"
  [ -f "$dir/package-lock.json" ] || return 0
  if [ -d "$dir/node_modules/puppeteer-core" ]; then return 0; fi
  echo "setup: installing the browser tests' node modules (tests/ui)"
  if ! (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error) >/tmp/mixture-npm.log 2>&1; then
    echo "setup: FAILED: npm ci in tests/ui (log: /tmp/mixture-npm.log): $(tail -1 /tmp/mixture-npm.log)" >&2
    exit 1
  fi
}

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  install_node_modules
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "setup: FAILED: not root and no sudo; install as root: apt-get install ${missing[*]}" >&2
    exit 1
  fi
fi
log=$(mktemp)
if ! { $SUDO apt-get update -q && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q \
       --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
  echo "setup: FAILED: apt-get could not install ${missing[*]} (log: $log): $(grep -E '^E:' "$log" | head -1)" >&2
  exit 1
fi
rm -f "$log"
echo "setup: installed ${#missing[@]} packages"
install_node_modules
