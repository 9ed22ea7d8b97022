#!/usr/bin/env bash
# Regenerate the package's shipped data deterministically (seed 0):
#   bags/                     3 simulated static test bags (participant P01: fast, normal, slow)
#   models/default_model.npz  BIP model trained on the full simulated 108-demonstration set
# Usage: tools/make_default_data.sh [PYTHON]   (about 30 s on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${1:-python3}"
rm -rf bags models/default_model.npz
"$PY" -m bip_ros.cli simulate --defaults --out . --quiet
