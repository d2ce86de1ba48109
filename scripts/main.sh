#!/usr/bin/env bash
# The main job: the full pipeline on the embedded default anatomy (the phantom).
# Outputs go to out/default (or the directory given as the first argument); more arguments
# are passed to `nape run` (e.g. --dry-run, --from clean).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
# `nape run` finds the stage tools next to its own executable: build them all.
cargo build --release --bins -q
out="${1:-out/default}"
shift || true
target/release/nape run pipelines/default.toml --out "$out" "$@"
