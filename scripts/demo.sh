#!/usr/bin/env bash
# The README's first command: set-up, build, then the demo on freshly rendered scenes.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
build/apps/endoscale/endoscale demo "$@"
