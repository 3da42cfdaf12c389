#!/usr/bin/env bash
# Set-up if needed, build, and run the main job: a short MixTURE training run on pp_easy that
# ends with the steps-to-win of the evaluation protocol. Pass a run directory to choose where
# it goes (default out/quickstart; an existing run there is resumed or reported).
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$MIXTURE_ROOT/deploy/setup.sh"
mixture_build --target mixture
out="${1:-$MIXTURE_ROOT/out/quickstart}"
bin="$MIXTURE_BUILD/bin/mixture"
if [ -f "$out/summary.json" ]; then
  echo "quickstart: $out already holds a finished run:"; cat "$out/summary.json"; exit 0
elif [ -d "$out/state" ]; then
  "$bin" train --resume "$out"
else
  "$bin" train --preset pp_easy --method mixture --iterations 100 --out "$out"
fi
