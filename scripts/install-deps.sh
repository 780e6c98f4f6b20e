#!/usr/bin/env bash
# Installs every Debian package that meshlod's build, tests, demo and benchmarks use.
# Idempotent: when everything is present it only checks (no apt-get update).
#   scripts/install-deps.sh          build, tests and demo
#   scripts/install-deps.sh --bench  also the peers the benchmarks run (MeshLab)
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config clang-format
  # core libraries
  libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libopenmesh-dev
  libembree-dev
  libopenimageio-dev openimageio-tools
  libvtk9-dev
  libeigen3-dev libtbb-dev
  libtinygltf-dev libstb-dev
  libcli11-dev nlohmann-json3-dev libfmt-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  libmeshoptimizer-dev libtinyobjloader-dev libassimp-dev
  xvfb xauth
  # the MikkTSpace oracle of test_transfer (npm package mikktspace, run by node)
  nodejs
)
if [ "${1:-}" = "--bench" ]; then
  packages+=(meshlab)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Debian's nodejs comes without npm; other builds of nodejs (NodeSource) bundle it and conflict
# with Debian's npm package, so it is asked for only when the command is missing.
command -v npm > /dev/null || missing+=(npm)

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
