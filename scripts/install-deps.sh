#!/usr/bin/env bash
# Installs the Debian 12 packages bwthumb builds, tests and benchmarks with. Idempotent: only calls
# apt when something is missing. Keep in step with deploy/Dockerfile (a test checks).
set -euo pipefail

BUILD_PACKAGES=(
  g++ clang libclang-rt-14-dev cmake ninja-build pkg-config ca-certificates
  libembree-dev libtinygltf-dev libopencv-dev libpotrace-dev libcpp-httplib-dev nlohmann-json3-dev
  libdraco-dev libmeshoptimizer-dev libpng-dev zlib1g-dev libssl-dev libhiredis-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcgal-dev libeigen3-dev libopenvdb-dev lib3mf-dev libtinyobjloader-dev
  curl python3 python3-yaml
)
# What the test suite adds (the browser test of the playground page; redis-server for the
# work-queue backfill test, tests/deploy/queue_backfill.py; nodejs and npm for the Khronos
# glTF-Validator that checks the fill style's GLB, tests/fill/validate_glb.js); `--tests` adds them.
TEST_PACKAGES=(chromium chromium-driver python3-selenium redis-server nodejs npm)
# npm packages the tests add (global install; `--tests`).
TEST_NPM_PACKAGES=(gltf-validator)
# Optional extras for benchmarks and the gallery (peers, load generator); `--extras` adds them.
EXTRA_PACKAGES=(f3d xvfb xauth wrk gnuplot-nox time)

want=("${BUILD_PACKAGES[@]}")
npm_want=()
for arg in "$@"; do
  case "$arg" in
    --tests) want+=("${TEST_PACKAGES[@]}"); npm_want+=("${TEST_NPM_PACKAGES[@]}") ;;
    --extras) want+=("${EXTRA_PACKAGES[@]}") ;;
    *) echo "install-deps: unknown option $arg (--tests, --extras)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${want[@]}"; do
  # Node.js builds from elsewhere (NodeSource) bundle npm and conflict with Debian's npm package.
  if [[ $p == npm ]] && command -v npm >/dev/null 2>&1; then continue; fi
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
if ((${#missing[@]} > 0)); then
  echo "install-deps: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# npm packages: only those not installed globally yet (idempotent).
if ((${#npm_want[@]} > 0)); then
  npm_root="$(npm root -g)"
  for p in "${npm_want[@]}"; do
    if [[ ! -f "$npm_root/$p/package.json" ]]; then
      echo "install-deps: npm install -g $p" >&2
      # Not fatal: without the registry the tests that need the package skip with a message.
      $SUDO npm install -g --no-fund --no-audit "$p" >/dev/null ||
        echo "install-deps: npm install -g $p failed; the tests that need it will skip" >&2
    fi
  done
fi
