#!/usr/bin/env bash
# Installs every Debian package that meshlod's build, tests, demo and benchmarks use.
# Idempotent: when everything is present it only checks (no apt-get update).
#   scripts/install-deps.sh          build, tests and demo
#   scripts/install-deps.sh --bench  also the peers the benchmarks run (MeshLab)
#   scripts/install-deps.sh --fuzz   also clang and its libFuzzer runtime (make fuzz)
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config clang-format
  # core libraries
  libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libopenmesh-dev
  libembree-dev
  libopenimageio-dev openimageio-tools
  libnvtt-dev
  libvtk9-dev
  libeigen3-dev libtbb-dev
  libtinygltf-dev libstb-dev
  libcli11-dev nlohmann-json3-dev libfmt-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  libmeshoptimizer-dev libtinyobjloader-dev libassimp-dev
  # meshlod-view renders through X even off screen: a virtual display and Mesa's software OpenGL
  xvfb xauth libgl1-mesa-dri
  # JavaScript test oracles: the npm packages below, and the MikkTSpace oracle of test_transfer
  nodejs
  # a real browser for the engine test of `meshlod build` (Babylon.js on WebGL via SwiftShader)
  chromium
)
# Debian's nodejs needs its npm package; NodeSource's bundles npm.
command -v npm >/dev/null 2>&1 || packages+=(npm)
if [ "${1:-}" = "--bench" ]; then
  packages+=(meshlab)
fi
if [ "${1:-}" = "--fuzz" ]; then
  packages+=(clang libclang-rt-14-dev)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# npm packages the tests use as oracles, pinned, in .npm-tools/ of the repository (ignored by
# git). Installed once; the tests skip with a message naming this script when they are absent.
npm_packages=(gltf-validator@2.0.0-dev.3.10 @babylonjs/core@9.33.1 @babylonjs/loaders@9.33.1
  puppeteer-core@24.43.1)  # drives Debian's chromium; 24.x still runs on bookworm's node 18
npm_root="$(cd "$(dirname "$0")/.." && pwd)/.npm-tools"
npm_missing=()
for p in "${npm_packages[@]}"; do
  name="${p%@*}"
  [ -d "$npm_root/node_modules/$name" ] || npm_missing+=("$p")
done
if [ ${#npm_missing[@]} -gt 0 ]; then
  echo "install-deps: npm install ${npm_missing[*]}" >&2
  npm install --silent --no-audit --no-fund --prefix "$npm_root" "${npm_missing[@]}"
fi
