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
# work-queue backfill test, tests/deploy/queue_backfill.py); `--tests` adds them.
TEST_PACKAGES=(chromium chromium-driver python3-selenium redis-server)
# Optional extras for benchmarks and the gallery (peers, load generator); `--extras` adds them.
EXTRA_PACKAGES=(f3d xvfb xauth wrk gnuplot-nox time)

want=("${BUILD_PACKAGES[@]}")
for arg in "$@"; do
  case "$arg" in
    --tests) want+=("${TEST_PACKAGES[@]}") ;;
    --extras) want+=("${EXTRA_PACKAGES[@]}") ;;
    *) echo "install-deps: unknown option $arg (--tests, --extras)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${want[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]} == 0)); then
  exit 0
fi
echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
