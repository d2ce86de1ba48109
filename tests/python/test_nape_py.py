"""The Python package `nape` (crates/nape-py, built into .venv by maturin) against the Rust
runtime and the C ABI.

- After 100 steps of the phantom flexion at dt = 1/60 s, the state digest computed in Python
  (`nape.python_state_digest`, from the numpy arrays), in Rust (`World.state_digest`) and in
  C (tests/c/flexion_digest.c, compiled here against libnape_capi.a) are the same number.
- Real behaviour: array shapes and contents against the file read by the independent
  pure-Python reader (nape_model.py), zero-copy views that follow the steps and cannot be
  written, inputs that reach the world, and errors as exceptions carrying the message.

Models: the flexion and jaw-open scene bakes among NAPE_MODELS (scripts/test.sh bakes them).
The C library: NAPE_CAPI_LIB (default: the newer of target/release/deps/libnape_capi.a and
target/release/libnape_capi.a).
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import nape
import nape_model

ROOT = Path(__file__).resolve().parents[2]
# `cargo test` leaves the static library in target/release/deps/, `cargo build` copies it up.
_CAPI_CANDIDATES = [ROOT / "target/release/deps/libnape_capi.a", ROOT / "target/release/libnape_capi.a"]
CAPI_LIB = Path(
    os.environ.get("NAPE_CAPI_LIB")
    or max(_CAPI_CANDIDATES, key=lambda p: p.stat().st_mtime if p.exists() else 0)
)
DT = 1.0 / 60.0
STEPS = 100


def _scene_bake(scene):
    models = [Path(p) for p in os.environ.get("NAPE_MODELS", "").split(os.pathsep) if p]
    for m in models:
        if m.name == f"{scene}.nape" and m.exists():
            return m
    if os.environ.get("CI") == "true":
        pytest.fail(f"NAPE_MODELS lists no {scene}.nape scene bake (scripts/test.sh makes one)")
    pytest.skip(f"no {scene}.nape scene bake in NAPE_MODELS")


@pytest.fixture(scope="module")
def flexion_path():
    return _scene_bake("flexion")


@pytest.fixture(scope="module")
def jaw_path():
    return _scene_bake("jaw-open")


@pytest.fixture(scope="module")
def flexion_stepped(flexion_path):
    world = nape.Model.load(flexion_path).world()
    for _ in range(STEPS):
        world.step(DT)
    return world


def test_the_package_is_the_extension_not_a_local_module():
    # tests/python holds nape_model.py (the format reader), not a nape.py: `import nape` must
    # find the installed wheel, and both modules coexist.
    assert Path(nape.__file__).parent.name == "nape"
    assert "site-packages" in nape.__file__, nape.__file__
    assert nape_model.__name__ == "nape_model" and hasattr(nape_model, "load_model")
    assert nape._nape.__file__.endswith(".abi3.so"), nape._nape.__file__


def test_flexion_digest_is_the_same_in_python_rust_and_c(flexion_path, flexion_stepped, tmp_path):
    world = flexion_stepped
    assert world.time == pytest.approx(STEPS * DT, abs=1e-12)
    py_digest = nape.python_state_digest(world)
    rust_digest = world.state_digest()
    assert py_digest == rust_digest, f"python {py_digest:#018x} != rust {rust_digest:#018x}"

    if not CAPI_LIB.exists():
        pytest.fail(f"{CAPI_LIB} is missing: build nape-capi (cargo build --release -p nape-capi) or set NAPE_CAPI_LIB")
    exe = tmp_path / "flexion_digest"
    subprocess.run(
        ["cc", "-std=c99", "-O2", "-I", str(ROOT / "crates/nape-capi/include"),
         str(ROOT / "tests/c/flexion_digest.c"), str(CAPI_LIB),
         "-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl", "-lc", "-o", str(exe)],
        check=True,
    )
    out = subprocess.run([str(exe), str(flexion_path), str(STEPS)], check=True, capture_output=True, text=True)
    fields = dict(line.split(" ", 1) for line in out.stdout.splitlines())
    assert int(fields["digest_c"], 16) == py_digest, out.stdout
    assert int(fields["digest_abi"], 16) == py_digest, out.stdout
    print(f"flexion digest after {STEPS} steps: {py_digest:#018x}")


def test_the_digest_changes_with_the_state(flexion_path):
    world = nape.Model.load(flexion_path).world()
    rest = world.state_digest()
    assert nape.python_state_digest(world) == rest
    world.step(DT)
    assert world.state_digest() != rest
    # One bit of one coordinate changes the digest.
    skin = world.skin_positions()
    bumped = skin.copy()
    bumped[0, 0] = np.nextafter(bumped[0, 0], np.inf)
    fe = [world.fe_nodes(i) for i in range(world.fe_body_count)]
    assert nape.digest_arrays(skin, *fe, world.body_poses()) == world.state_digest()
    assert nape.digest_arrays(bumped, *fe, world.body_poses()) != world.state_digest()


def test_shapes_and_rest_state_match_the_file(jaw_path):
    model = nape.Model.load(jaw_path)
    raw = nape_model.load_model(jaw_path)
    world = model.world()
    skin = world.skin_positions()
    assert skin.shape == (model.skin_vertex_count, 3) and skin.dtype == np.float64
    np.testing.assert_allclose(skin, raw["skin.vertices"], rtol=0, atol=1e-12)
    offsets = raw["fe.body_node_offsets"]
    assert len(model.fe_body_names) == world.fe_body_count == len(offsets) - 1
    for i in range(world.fe_body_count):
        np.testing.assert_array_equal(world.fe_nodes(i), raw["fe.nodes"][offsets[i]:offsets[i + 1]])
    particles = world.particle_positions()
    assert particles.shape[1] == 3 and particles.shape[0] >= model.fe_node_count
    poses = world.body_poses()
    assert poses.shape == (world.body_count, 7) == (len(model.body_names), 7)
    np.testing.assert_allclose(poses[:, :3], raw["bodies.rest_translation"], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-12)
    assert model.scene == "jaw-open"
    assert world.activations().shape == (len(model.actuator_names),)
    kinetic, potential = world.energy()
    assert np.isfinite(kinetic) and np.isfinite(potential)


def test_views_are_zero_copy_read_only_and_follow_the_steps(jaw_path):
    world = nape.Model.load(jaw_path).world()
    fe0 = world.fe_nodes(0)
    particles = world.particle_positions()
    assert np.shares_memory(fe0, particles)
    address = particles.__array_interface__["data"][0]
    before = fe0.copy()
    with pytest.raises(ValueError):
        fe0[0, 0] = 1.0
    report = world.step(DT)
    assert report["solves"] >= 1 and report["time"] == pytest.approx(DT)
    # The same memory, updated in place: the runtime keeps its particle storage in place
    # (the views rely on it).
    assert world.particle_positions().__array_interface__["data"][0] == address
    assert not np.array_equal(fe0, before), "the view shows the stepped state"
    np.testing.assert_array_equal(fe0, world.fe_nodes(0))
    del world  # the views keep the world alive
    assert np.isfinite(fe0).all()


def test_from_bytes_steps_like_load(jaw_path):
    a = nape.Model.load(jaw_path).world()
    b = nape.Model.from_bytes(jaw_path.read_bytes()).world()
    for _ in range(3):
        a.step(DT)
        b.step(DT)
    assert a.state_digest() == b.state_digest()


def test_inputs_reach_the_world(jaw_path):
    model = nape.Model.load(jaw_path)
    raw = nape_model.load_model(jaw_path)
    motion = raw["bodies.motion"]
    children = raw["joints.bodies"][:, 1]
    driven = [j for j, c in enumerate(children) if motion[c] == 1]
    assert driven, "the jaw-open bake drives kinematic joints"
    world = model.world()
    name = model.joint_names[driven[0]]
    world.set_joint_values(name, [0.02, 0.0, 0.0])
    world.step(DT)
    assert world.joint_angles(name)[0] == pytest.approx(0.02, abs=1e-9)
    world.clear_joint_values(driven[0])
    # A constant external force moves the particle it is on, and clearing it stops it.
    pushed = model.world()
    pushed.set_particle_force(0, [0.0, 0.0, 5.0])
    free = model.world()
    for _ in range(3):
        pushed.step(DT)
        free.step(DT)
    assert pushed.particle_positions()[0][2] > free.particle_positions()[0][2] + 1e-6
    pushed.clear_external_forces()
    with pytest.raises(ValueError, match="particle"):
        pushed.set_particle_force(10**9, [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="not finite"):
        pushed.set_particle_force(0, [float("nan"), 0.0, 0.0])
    if model.actuator_names:
        world.set_activation(model.actuator_names[0], 0.4)
        assert world.activations()[0] == 0.4


def test_errors_are_exceptions_with_the_message(jaw_path, tmp_path):
    bad = tmp_path / "bad.nape"
    bad.write_bytes(b"\x00" * 4)
    with pytest.raises(nape.FormatError, match="bad.nape.*truncated"):
        nape.Model.load(bad)
    assert issubclass(nape.FormatError, nape.NapeError)
    with pytest.raises(OSError, match="missing.nape"):
        nape.Model.load(tmp_path / "missing.nape")
    corrupt = bytearray(jaw_path.read_bytes())
    corrupt[-1] ^= 0xFF
    with pytest.raises(nape.FormatError, match="digest"):
        nape.Model.from_bytes(bytes(corrupt))
    model = nape.Model.load(jaw_path)
    world = model.world()
    with pytest.raises(ValueError, match="time step"):
        world.step(0.0)
    with pytest.raises(ValueError, match="range"):
        world.set_activation(0, 1.5)
    with pytest.raises(KeyError, match="no joint named"):
        world.set_joint_values("no-such-joint", [0.0, 0.0, 0.0])
    with pytest.raises(IndexError):
        world.fe_nodes(world.fe_body_count)
    with pytest.raises(ValueError, match="integrator"):
        model.world(integrator="rk4")


def test_reduced_fe_pieces_step_the_flexion_close_to_the_full_model(flexion_path):
    model = nape.Model.load(flexion_path)
    full, reduced = model.world(), model.world(reduced_modes=12)
    for _ in range(30):
        full.step(DT)
        reduced.step(DT)
    gap = np.linalg.norm(full.skin_positions() - reduced.skin_positions(), axis=1)
    # Another model (a frame and 12 modes per FE piece), so not the same skin, but within
    # millimetres of it after half a second.
    assert 0.0 < gap.max() < 5e-3, gap.max()
    # Only the large pieces reduced: more unknowns than every piece reduced, fewer than none.
    partly = model.world(reduced_modes=12, reduced_min_nodes=300)
    assert reduced.dofs < partly.dofs < full.dofs, (reduced.dofs, partly.dofs, full.dofs)


def test_bdf2_steps_the_flexion_close_to_backward_euler(flexion_path):
    model = nape.Model.load(flexion_path)
    be, bdf2 = model.world(), model.world(integrator="bdf2")
    for _ in range(30):
        be.step(DT)
        bdf2.step(DT)
    gap = np.linalg.norm(be.skin_positions() - bdf2.skin_positions(), axis=1)
    # The same model by another integrator: not the same path (BDF2 is second order, backward
    # Euler first), but within millimetres of it after half a second.
    assert 0.0 < gap.max() < 5e-3, gap.max()
