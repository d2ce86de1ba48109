"""Real clients read what nape-export writes (docs/export.md), compared with the trajectory
read here by the Python `mcap` library, independently of the exporter's Rust reader:

- every `motion.glb` of the pipeline run passes the Khronos glTF-Validator (npm
  `gltf-validator` in tests/js, run by tests/js/validate-gltf.mjs) with 0 errors, and so does
  an export at 24 fps;
- the glb's morph targets plus their base are the recorded skin and LBS skin positions in
  glTF axes (x, z, -y), and its bone channels the recorded poses;
- usd-core (`pxr`) opens the `.usdc` and `.usda` exports: Z up, metres, time code k at
  k / fps, skin and LBS skin points and bone transforms equal to the recording to 1e-6 m;
- without usd-core the exporter says so, exits 1 and leaves no file.

The run: the pipeline output NAPE_RUN_DIR (scripts/test.sh: target/test-models/default, whose
`sim/<scene>/` holds each scene's trajectory, model and motion.glb), the built `nape-export`
in NAPE_BIN_DIR (default target/release).
"""

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("NAPE_BIN_DIR", ROOT / "target" / "release"))
BIN = BIN_DIR / "nape-export"
VALIDATOR = ROOT / "tests" / "js" / "validate-gltf.mjs"
SCENE = "jaw-open"  # the smallest of the six recordings
TOL = 1e-6  # m


def _run_dir():
    d = os.environ.get("NAPE_RUN_DIR")
    if d and (Path(d) / "sim" / SCENE / "trajectory.mcap").exists():
        return Path(d)
    if os.environ.get("CI") == "true":
        pytest.fail("NAPE_RUN_DIR names no pipeline run with sim/jaw-open (scripts/test.sh makes one)")
    pytest.skip("no pipeline run in NAPE_RUN_DIR")


@pytest.fixture(scope="module")
def scene():
    d = _run_dir() / "sim" / SCENE
    if not BIN.exists():
        pytest.fail(f"{BIN} is not built (cargo build --release --bins)")
    return d


def _validate(paths):
    node = shutil.which("node")
    if node is None or not (ROOT / "tests" / "js" / "node_modules" / "gltf-validator").exists():
        pytest.fail("node and tests/js/node_modules/gltf-validator are needed (scripts/install-deps.sh)")
    p = subprocess.run([node, str(VALIDATOR), *map(str, paths)], capture_output=True, text=True)
    reports = [json.loads(line) for line in p.stdout.splitlines() if line.strip()]
    assert len(reports) == len(paths), p.stderr
    return p.returncode, reports


def _export(scene, out, *extra, env=None):
    return subprocess.run(
        [str(BIN), str(scene / "trajectory.mcap"), "--model", str(scene / "model.nape"), "--out", str(out), *extra],
        capture_output=True,
        text=True,
        env=env,
    )


def _recording(path):
    """Raw channels by log time (ns) as arrays, and /tf as {name: (t, q_xyzw)} by log time."""
    raw, tf = {}, {}
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages():
            if channel.message_encoding == "nape.f64le":
                rows, cols = int(channel.metadata["rows"]), int(channel.metadata["columns"])
                raw.setdefault(channel.topic, {})[m.log_time] = np.frombuffer(m.data, "<f8").reshape(rows, cols)
            elif channel.topic == "/tf":
                poses = {}
                for t in json.loads(m.data)["transforms"]:
                    tr, r = t["translation"], t["rotation"]
                    poses[t["child_frame_id"]] = (
                        np.array([tr["x"], tr["y"], tr["z"]]),
                        np.array([r["x"], r["y"], r["z"], r["w"]]),
                    )
                tf[m.log_time] = poses
    return raw, tf


def _nearest(by_time, t):
    keys = np.array(sorted(by_time))
    return by_time[int(keys[np.argmin(np.abs(keys - round(t * 1e9)))])]


def _gltf_axes(p):
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def _rotation(q):
    """The rotation matrix of a unit quaternion [x, y, z, w]."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _read_glb(path):
    b = Path(path).read_bytes()
    magic, version, length = struct.unpack_from("<4sII", b, 0)
    assert (magic, version, length) == (b"glTF", 2, len(b))
    jlen, jtype = struct.unpack_from("<I4s", b, 12)
    assert jtype == b"JSON"
    doc = json.loads(b[20 : 20 + jlen])
    blen, btype = struct.unpack_from("<I4s", b, 20 + jlen)
    assert btype == b"BIN\0"
    blob = b[28 + jlen : 28 + jlen + blen]

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a["type"]]
        dtype = {5126: "<f4", 5125: "<u4"}[a["componentType"]]
        start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        return np.frombuffer(blob, dtype, a["count"] * n, start).reshape(a["count"], n)

    return doc, accessor


def test_every_pipeline_glb_passes_the_khronos_validator(scene):
    glbs = sorted(scene.parent.glob("*/motion.glb"))
    assert len(glbs) >= 1
    code, reports = _validate(glbs)
    for r in reports:
        assert r["errors"] == 0, r["issues"][:10]
    assert code == 0


def test_an_export_at_24_fps_passes_the_validator(scene, tmp_path):
    out = tmp_path / "m24.glb"
    p = _export(scene, out, "--fps", "24", "--layers", "skin,bones,muscles,springs")
    assert p.returncode == 0, p.stderr
    code, (r,) = _validate([out])
    assert (code, r["errors"]) == (0, 0), r["issues"][:10]
    assert r["info"]["animationCount"] == 1 and r["info"]["hasMorphTargets"]


def test_glb_morph_targets_and_bones_are_the_recording(scene):
    doc, accessor = _read_glb(scene / "motion.glb")
    raw, tf = _recording(scene / "trajectory.mcap")
    (anim,) = doc["animations"]
    assert anim["name"] == SCENE
    names = {n.get("name"): i for i, n in enumerate(doc["nodes"])}
    top = [doc["nodes"][i]["name"] for i in doc["scenes"][doc["scene"]]["nodes"]]
    assert top == ["bones", "muscles", "skin", "skin_lbs", "springs"]
    times = None
    for node_name, topic in [("skin", "/nape/skin_positions"), ("skin_lbs", "/nape/lbs/skin_positions")]:
        prim = doc["meshes"][doc["nodes"][names[node_name]]["mesh"]]["primitives"][0]
        base = accessor(prim["attributes"]["POSITION"]).astype(float)
        ch = next(c for c in anim["channels"] if c["target"] == {"node": names[node_name], "path": "weights"})
        times = accessor(anim["samplers"][ch["sampler"]]["input"])[:, 0]
        assert len(prim["targets"]) == len(times)
        for k, target in enumerate(prim["targets"]):
            got = base + accessor(target["POSITION"])
            want = _gltf_axes(_nearest(raw[topic], float(times[k])))
            assert np.abs(got - want).max() < TOL, (node_name, k)
    fps = 1 / np.diff(times).mean()
    assert abs(times[-1] * fps - (len(times) - 1)) < 1e-3
    bone_nodes = doc["nodes"][names["bones"]]["children"]
    for c in anim["channels"]:
        n = c["target"]["node"]
        if n not in bone_nodes:
            continue
        name = doc["nodes"][n]["name"]
        s = anim["samplers"][c["sampler"]]
        keys = accessor(s["input"])[:, 0]
        values = accessor(s["output"])
        for t, v in zip(keys, values):
            tr, q = _nearest(tf, float(t))[name]
            if c["target"]["path"] == "translation":
                assert np.abs(v - _gltf_axes(tr)).max() < TOL, name
            else:
                want = np.array([q[0], q[2], -q[1], q[3]])
                assert abs(abs(float(np.dot(v, want))) - 1) < 1e-6, name


@pytest.mark.parametrize("ext", ["usdc", "usda"])
def test_usd_time_samples_are_the_recording(scene, tmp_path, ext):
    from pxr import Gf, Usd, UsdGeom

    out = tmp_path / f"motion.{ext}"
    env = dict(os.environ, NAPE_PYTHON=sys.executable)
    p = _export(scene, out, "--layers", "skin,bones,muscles,springs", env=env)
    assert p.returncode == 0, p.stderr
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    fps = stage.GetTimeCodesPerSecond()
    n = int(stage.GetEndTimeCode()) + 1
    root = stage.GetDefaultPrim()
    assert root.GetName() == SCENE.replace("-", "_")
    raw, tf = _recording(scene / "trajectory.mcap")
    t0 = min(raw["/nape/skin_positions"]) * 1e-9
    assert n == int(round((max(raw["/nape/skin_positions"]) * 1e-9 - t0) * fps)) + 1
    for prim_name, topic in [("skin", "/nape/skin_positions"), ("skin_lbs", "/nape/lbs/skin_positions")]:
        mesh = UsdGeom.Mesh(root.GetChild(prim_name))
        attr = mesh.GetPointsAttr()
        assert attr.GetNumTimeSamples() == n
        for k in range(n):
            got = np.array(attr.Get(Usd.TimeCode(k)), dtype=float)
            want = _nearest(raw[topic], t0 + k / fps)
            assert np.abs(got - want).max() < TOL, (prim_name, k)
    bones = root.GetChild("bones")
    checked = 0
    for b in bones.GetChildren():
        name = b.GetCustomDataByKey("nape:name")
        xf = UsdGeom.Xformable(b)
        for k in range(0, n, 5):
            m = xf.ComputeLocalToWorldTransform(Usd.TimeCode(k))
            tr, q = _nearest(tf, t0 + k / fps)[name]
            assert np.abs(np.array(m.ExtractTranslation()) - tr).max() < TOL, name
            r = _rotation(q)
            for e in np.eye(3):
                assert np.abs(np.array(m.TransformDir(Gf.Vec3d(*e))) - r @ e).max() < 1e-9, name
            checked += 1
    assert checked > 0
    muscles = root.GetChild("muscles").GetChildren()
    assert muscles and all(UsdGeom.Mesh(m).GetPointsAttr().GetNumTimeSamples() == n for m in muscles)
    assert UsdGeom.BasisCurves(root.GetChild("springs")).GetPointsAttr().GetNumTimeSamples() == n


def test_usd_without_usd_core_says_so_and_leaves_nothing(scene, tmp_path):
    fake = tmp_path / "fake"
    (fake / "pxr").mkdir(parents=True)
    (fake / "pxr" / "__init__.py").write_text("raise ImportError('usd-core hidden by the test')\n")
    env = dict(os.environ, NAPE_PYTHON=sys.executable, PYTHONPATH=str(fake))
    out = tmp_path / "out" / "motion.usdc"
    out.parent.mkdir()
    p = _export(scene, out, env=env)
    assert p.returncode == 1
    assert "usd-core is not installed" in p.stderr and "pip install usd-core" in p.stderr, p.stderr
    assert list(out.parent.iterdir()) == []
