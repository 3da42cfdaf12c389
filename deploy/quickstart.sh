#!/usr/bin/env bash
# Set-up if needed, build, and run the main job: generate pp_easy heuristic demonstrations and
# print the heuristic's steps-to-win statistics.
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$MIXTURE_ROOT/deploy/setup.sh"
mixture_build --target mixture
out="${1:-$MIXTURE_ROOT/out/quickstart}"
mkdir -p "$out"
bin="$MIXTURE_BUILD/bin/mixture"
"$bin" demos generate --env pp_easy --steps 10000 --seed 42 --out "$out/pp_easy.demo"
"$bin" demos inspect "$out/pp_easy.demo"
"$bin" envs stats --env pp_easy --policy random --episodes 1000 --seed 1
"$bin" envs stats --env pp_easy --policy heuristic --episodes 1000 --seed 1
