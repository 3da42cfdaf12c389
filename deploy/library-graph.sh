#!/usr/bin/env bash
# Regenerates docs/img/libraries.png (and docs/img/libraries.dot) from CMake's --graphviz
# output: our libraries and the packaged libraries they link, test and tool executables left
# out. Needs graphviz (apt-get install graphviz). Usage: deploy/library-graph.sh [BUILD_DIR]
set -euo pipefail
case "${1:-}" in -h|--help) sed -n 2,4p "$0"; exit 0;; esac
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
command -v dot >/dev/null || { echo "library-graph: needs graphviz's dot (apt-get install graphviz)" >&2; exit 1; }
[ -f "$build/CMakeCache.txt" ] || { echo "library-graph: $build is not a configured build folder" >&2; exit 1; }
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
cat > "$build/CMakeGraphVizOptions.cmake" <<'OPTS'
set(GRAPHVIZ_EXECUTABLES FALSE)
set(GRAPHVIZ_GENERATE_PER_TARGET FALSE)
set(GRAPHVIZ_GENERATE_DEPENDERS FALSE)
set(GRAPHVIZ_IGNORE_TARGETS "mixture_idl_gen;.*_test$;dds_echo;gtest.*;GTest.*;gmock.*;mixture$")
OPTS
(cd "$build" && cmake --graphviz="$work/graph.dot" . >/dev/null)
# Keep our libraries and the packages they name; shorten the long library paths.
# Keep our libraries and the packages they name (no legend, no linker flags); shorten the
# long library paths to their names.
sed -E -e '/-Wl,/d' -e '/subgraph clusterLegend/,/^}/d' \
    -e 's#"/[^"]*/lib([A-Za-z0-9_+-]+)\.(so|a)[^"]*"#"\1"#g' "$work/graph.dot" > "$root/docs/img/libraries.dot"
dot -Tpng -Gdpi=80 "$root/docs/img/libraries.dot" -o "$root/docs/img/libraries.png"
echo "library-graph: docs/img/libraries.png"
