#!/usr/bin/env bash
# Installs every Debian package mixture's build and tests need. Idempotent: installs only what
# is missing and says what it installs. Fails with one clear line when it cannot.
set -euo pipefail

PACKAGES=(
  build-essential cmake ccache pkg-config
  cyclonedds-dev cyclonedds-tools
  libtorch-dev libopenblas0-pthread
  libeigen3-dev libprotobuf-dev protobuf-compiler
  libspdlog-dev libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev
  iproute2 gnuplot-nox
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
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
