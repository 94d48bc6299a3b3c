#!/usr/bin/env bash
# Set up semmap and run its demo on the embedded default (a simulated guided tour).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/semmap demo "$@"
