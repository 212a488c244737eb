#!/usr/bin/env bash
# The README's test command: set-up, build, every test through CTest; then the sanitizer suite
# (scripts/sanitize.sh: ASan + UBSan unit tests and a short run of each fuzz target).
# ENDOSCALE_SKIP_SANITIZE=1 stops after the first part.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
ctest --test-dir build -j"$(nproc)" --output-on-failure
if [[ "${ENDOSCALE_SKIP_SANITIZE:-0}" != "1" ]]; then
  scripts/sanitize.sh
fi
