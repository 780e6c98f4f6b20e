#!/usr/bin/env bash
# make demo: runs the pipeline on the scan shipped in the repo and writes out/.
set -euo pipefail
bin=$1 input=$2 out=$3
mkdir -p "$out"
echo "== meshlod info $input"
"$bin/meshlod" info "$input"
"$bin/meshlod" info --json "$input" > "$out/info.json"
echo "== meshlod measure $input $input (a mesh against itself: 0)"
"$bin/meshlod" measure --json "$input" "$input" > "$out/measure-self.json"
"$bin/meshlod" measure "$input" "$input"
echo "wrote $out/info.json $out/measure-self.json"
