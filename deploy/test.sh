#!/usr/bin/env bash
# Set-up if needed, build, and run the whole test suite with ctest (long runs excluded;
# pass `-L long` or other ctest arguments to choose).
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$MIXTURE_ROOT/deploy/setup.sh"
mixture_build
cd "$MIXTURE_BUILD"
if [ $# -eq 0 ]; then set -- -LE long; fi
ctest --output-on-failure -j "$MIXTURE_JOBS" --timeout 600 "$@"
