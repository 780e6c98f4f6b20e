#!/usr/bin/env bash
# make demo: runs what meshlod can do today on the scan shipped in the repo; writes out/.
set -euo pipefail
bin=$1 input=$2 out=$3
mkdir -p "$out"
echo "== meshlod info $input"
"$bin/meshlod" info "$input"
"$bin/meshlod" info --json "$input" > "$out/info.json"
echo "== meshlod simplify to 10% (seams kept, texture carried into the GLB)"
"$bin/meshlod" simplify "$input" "$out/head-10pct.glb" --ratio 0.1 --report "$out/head-10pct.json"
echo "== meshlod measure original vs 10% level"
"$bin/meshlod" measure "$input" "$out/head-10pct.glb"
echo "== meshlod chain: halve down to 1%"
"$bin/meshlod" chain "$input" "$out/chain"
echo "== meshlod bake: the scan's normals and colour texture onto its 1% level (into the UVs the simplifier kept)"
"$bin/meshlod" simplify "$input" "$out/head-1pct.ply" --ratio 0.01
"$bin/meshlod" bake "$input" "$out/head-1pct.ply" -o "$out/bake" --size 1024
echo "== meshlod build: the engine asset, a GLB with MSFT_lod, maps baked onto every level, and its report"
"$bin/meshlod" build "$input" -o "$out/head-lods.glb" --levels 0.25,0.05,0.01 --bake normal,color --texture-size 512
echo "== meshlod-view: every level's error map on one colour scale"
# VTK renders through X even off screen: a virtual display when there is none.
display=()
[ -n "${DISPLAY:-}" ] || display=(xvfb-run -a -s "-screen 0 1920x1080x24")
"${display[@]}" "$bin/meshlod-view" "$out/chain" --montage "$out/error-montage.png" \
  --level 4 --view iso --screenshot "$out/error-view-lod4.png"
echo "wrote $out/info.json, $out/head-10pct.glb (+ .json report), $out/chain/lod*.glb, $out/chain/report.json,"
echo "      $out/bake/{lod.glb,normal.png,color.png,summary.json}, $out/head-lods.glb (+ .report.json),"
echo "      $out/error-montage.png and $out/error-view-lod4.png"
