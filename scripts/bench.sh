#!/usr/bin/env bash
# make bench: runs every benchmark and writes its Markdown report to benchmarks/results/.
# Usage: scripts/bench.sh <bin dir>   (works from any directory; reports land in the repository)
# Each benchmark skips with a message (exit 0) when ../shared/data is absent.
set -euo pipefail
bin=$(cd "$1" && pwd)  # absolute: the script moves to the repository root
cd "$(dirname "$0")/.."
mkdir -p benchmarks/results

# One line per benchmark: executable and report. Append new benchmarks here.
benchmarks=(
  "bench_readers benchmarks/results/readers.md"
  "bench_simplify benchmarks/results/simplify.md"
  "bench_scale benchmarks/results/scale.md"
  "bench_bake benchmarks/results/bake.md"
  "bench_build benchmarks/results/build.md"
  "bench_textures benchmarks/results/textures.md"
)

# bench_simplify draws its chart with VTK, which renders offscreen only through X: without a
# display it runs under a virtual one.
display_wrapper() {
  if [ "$1" = bench_simplify ] && [ -z "${DISPLAY:-}" ]; then echo "xvfb-run -a"; fi
}

for entry in "${benchmarks[@]}"; do
  read -r name report <<<"$entry"
  echo "== $name -> $report"
  $(display_wrapper "$name") "$bin/$name" "$report"
done
