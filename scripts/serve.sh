#!/usr/bin/env bash
# Quick start 1: install what is missing, build, and run the server on its embedded defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
exec build/bin/bwthumb-server "$@"
