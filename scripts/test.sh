#!/usr/bin/env bash
# The test command: installs missing dependencies, then runs every Rust test (release build:
# the real-anatomy tests are heavy) and the Python real-client tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh

# The end-to-end tests (tests/) run the built tools.
echo "-- [+${SECONDS}s] build the tools"
cargo build --release --bins
echo "-- [+${SECONDS}s] cargo test"
cargo test --workspace --release
echo "-- [+${SECONDS}s] Rust tests done"

if [ -d tests/python ] && compgen -G "tests/python/test_*.py" >/dev/null; then
  # The Python reader loads real baked models: the main job's, and two scene bakes.
  echo "-- [+${SECONDS}s] bake models for the Python reader"
  models=target/test-models
  target/release/nape run pipelines/default.toml --out "$models/default" >/dev/null
  for scene in flexion jaw-open; do
    target/release/nape-bake --pipeline pipelines/default.toml --artifacts "$models/default" \
      --scene "pipelines/scenes/$scene.toml" --out "$models/$scene.nape"
  done
  NAPE_MODELS="$models/default/bake/model.nape:$models/flexion.nape:$models/jaw-open.nape" \
  NAPE_BIN_DIR="$(pwd)/target/release" .venv/bin/python -m pytest -q tests/python
fi
