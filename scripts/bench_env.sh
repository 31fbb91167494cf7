#!/usr/bin/env bash
# Run the environment/question-engine benchmark and keep its JSON, named by date and commit.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p data/bench
commit=$(git rev-parse --short HEAD 2>/dev/null || echo nogit)
out="data/bench/bench-$(date +%Y%m%d-%H%M%S)-${commit}.json"
.venv/bin/ane bench --out "$out" "$@"
echo "wrote $out" >&2
