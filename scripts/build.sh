#!/usr/bin/env bash
# Installs what is missing (as root), configures and builds endoscale in build/.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! scripts/install-deps.sh --check >/dev/null; then
  if [[ $(id -u) -eq 0 ]]; then scripts/install-deps.sh; else sudo scripts/install-deps.sh; fi
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build build -j"$(nproc)"
