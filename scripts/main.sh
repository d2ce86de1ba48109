#!/usr/bin/env bash
# The main job: the full pipeline on the embedded default anatomy (the phantom).
# Outputs go to out/default (or the directory given as the first argument).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cargo run --release -q -p nape -- run pipelines/default.toml --out "${1:-out/default}"
