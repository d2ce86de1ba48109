#!/usr/bin/env bash
# The test command: installs missing dependencies, then runs every Rust test (release build:
# the real-anatomy tests are heavy) and the Python real-client tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh

# The end-to-end tests (tests/) run the built tools.
echo "-- [+${SECONDS}s] build the tools"
cargo build --release --bins

# Real baked models, made once: the Python clients read them, and the C-ABI test
# (crates/nape-capi/tests/c_program.rs) steps the flexion bake.
echo "-- [+${SECONDS}s] bake test models"
models=target/test-models
target/release/nape run pipelines/default.toml --out "$models/default" >/dev/null
for scene in flexion jaw-open; do
  target/release/nape-bake --pipeline pipelines/default.toml --artifacts "$models/default" \
    --scene "pipelines/scenes/$scene.toml" --out "$models/$scene.nape"
done
export NAPE_FLEXION_MODEL="$(pwd)/$models/flexion.nape"

echo "-- [+${SECONDS}s] cargo test"
cargo test --workspace --release
echo "-- [+${SECONDS}s] Rust tests done"

if [ -d tests/python ] && compgen -G "tests/python/test_*.py" >/dev/null; then
  # The Python package nape (crates/nape-py): an abi3 wheel built by maturin in target/
  # (the runtime compiled for the Rust tests is reused), installed into .venv.
  echo "-- [+${SECONDS}s] build and install the Python package nape (maturin)"
  rm -f target/wheels/nape-*.whl
  .venv/bin/maturin build --release --quiet -i .venv/bin/python -m crates/nape-py/Cargo.toml \
    --out target/wheels
  .venv/bin/python -m pip install -q --force-reinstall --no-deps target/wheels/nape-*.whl
  # The Python clients load real baked models: the main job's, and two scene bakes. The C
  # library is where cargo test built it (only cargo build copies it up to target/release).
  NAPE_MODELS="$models/default/bake/model.nape:$models/flexion.nape:$models/jaw-open.nape" \
  NAPE_RUN_DIR="$(pwd)/$models/default" \
  NAPE_CAPI_LIB="$(pwd)/target/release/deps/libnape_capi.a" \
  NAPE_BIN_DIR="$(pwd)/target/release" .venv/bin/python -m pytest -q tests/python
fi

# The viewer (report/viewer.html; docs/report.md, "The viewer"): the committed bundle is
# current, and the page plays in headless Chromium, on the test models' own report (the
# export stage's motion.glb) and on fixture motion over their meshes
# (viewer/test/make_motion_glb.py, independent of nape-export).
echo "-- [+${SECONDS}s] viewer: bundle check and headless Chromium"
fixture=target/test-models/viewer-fixture
rm -rf "$fixture"
mkdir -p "$fixture"
cp -rs "$(pwd)/$models/default/." "$fixture/"
rm -rf "$fixture/report"
.venv/bin/python viewer/test/make_motion_glb.py --artifacts "$fixture" --scene flexion \
  --out "$fixture/sim/flexion/motion.glb"
target/release/nape-report --artifacts "$fixture" --out "$fixture/report" --scene flexion >/dev/null
NAPE_VIEWER_REPORTS="$(pwd)/$models/default/report:$(pwd)/$fixture/report" npm --prefix viewer test
echo "-- [+${SECONDS}s] viewer tests done"
