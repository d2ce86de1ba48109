"""Real clients read what nape-sim writes: the Python `mcap` library decodes every message of
trajectory.mcap, the Foxglove messages validate against Foxglove's own JSON Schemas (copies in
foxglove_schemas/, MIT, source in its README) and embed them byte for byte, and meshio reads
every VTU frame listed in frames.pvd.

The run: the built `nape-sim` (NAPE_BIN_DIR, default target/release) on the jaw-open scene bake
among NAPE_MODELS (scripts/test.sh bakes it), for 0.25 s of simulated time.
"""

import json
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import jsonschema
import meshio
import numpy as np
import pytest
from mcap.reader import make_reader

from nape_model import load_model

ROOT = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("NAPE_BIN_DIR", ROOT / "target" / "release"))
BIN = BIN_DIR / "nape-sim"
SCHEMAS = Path(__file__).resolve().parent / "foxglove_schemas"
FOXGLOVE = {"foxglove.FrameTransforms": "FrameTransforms.json", "foxglove.SceneUpdate": "SceneUpdate.json"}


def _model_path():
    models = [Path(p) for p in os.environ.get("NAPE_MODELS", "").split(os.pathsep) if p]
    for m in models:
        if "jaw-open" in m.name and m.exists():
            return m
    if os.environ.get("CI") == "true":
        pytest.fail("NAPE_MODELS lists no jaw-open scene bake (scripts/test.sh makes one)")
    pytest.skip("no jaw-open scene bake in NAPE_MODELS")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    model = _model_path()
    if not BIN.exists():
        pytest.fail(f"{BIN} is not built (cargo build --release --bins)")
    out = tmp_path_factory.mktemp("sim")
    subprocess.run(
        [str(BIN), str(model), "--out", str(out), "--duration", "0.25", "--vtu-every", "5", "--quiet"],
        check=True,
        capture_output=True,
    )
    return model, out, json.loads((out / "summary.json").read_text())


def _messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = list(reader.iter_messages())
    return summary, msgs


def test_summary_contract(run):
    _, _, s = run
    for key in ["steps", "dt", "wall_s", "steps_per_s", "failures", "min_scaled_jacobian", "max_energy_j"]:
        assert key in s
    assert s["failures"] == []
    assert s["steps"] == 15
    assert 0 < s["min_scaled_jacobian"] <= 1


def test_mcap_decodes_every_message(run):
    model_path, out, s = run
    summary, msgs = _messages(out / "trajectory.mcap")
    assert summary.statistics.message_count == len(msgs) == s["mcap_messages"]
    topics = {}
    for schema, channel, message in msgs:
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
        if channel.message_encoding == "json":
            assert schema is not None and schema.encoding == "jsonschema"
            assert isinstance(json.loads(message.data), dict)
        else:
            assert channel.message_encoding == "nape.f64le"
            assert schema is None
            rows, cols = int(channel.metadata["rows"]), int(channel.metadata["columns"])
            values = np.frombuffer(message.data, dtype="<f8")
            assert values.size == rows * cols
            assert np.all(np.isfinite(values))
    frames = s["steps"] + 1
    for topic in ["/tf", "/skin", "/muscles", "/nape/skin_positions", "/nape/fe_nodes", "/nape/energy"]:
        assert topics[topic] == frames, topic
    assert topics["/bones"] == 1
    # the first recorded skin is the model's rest skin
    m = load_model(model_path)
    first = next(msg for _, ch, msg in msgs if ch.topic == "/nape/skin_positions")
    rest = np.frombuffer(first.data, dtype="<f8").reshape(-1, 3)
    np.testing.assert_allclose(rest, m["skin.vertices"], atol=1e-12)


def test_foxglove_messages_match_foxgloves_schemas(run):
    _, out, _ = run
    _, msgs = _messages(out / "trajectory.mcap")
    validators = {}
    seen = set()
    tf_frames, bone_frames = set(), set()
    for schema, channel, message in msgs:
        if schema is None or not schema.name.startswith("foxglove."):
            continue
        reference = (SCHEMAS / FOXGLOVE[schema.name]).read_bytes()
        assert schema.data == reference, f"{schema.name} is not Foxglove's schema byte for byte"
        if schema.name not in validators:
            spec = json.loads(reference)
            cls = jsonschema.validators.validator_for(spec)
            cls.check_schema(spec)
            validators[schema.name] = cls(spec)
        doc = json.loads(message.data)
        validators[schema.name].validate(doc)
        seen.add(schema.name)
        if schema.name == "foxglove.FrameTransforms":
            for t in doc["transforms"]:
                assert t["parent_frame_id"] == "world"
                q = t["rotation"]
                assert abs(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 - 1) < 1e-9
                tf_frames.add(t["child_frame_id"])
        elif channel.topic == "/bones":
            bone_frames |= {e["frame_id"] for e in doc["entities"]}
        else:
            for e in doc["entities"]:
                for tri in e["triangles"]:
                    assert len(tri["indices"]) % 3 == 0
                    assert max(tri["indices"]) < len(tri["points"])
    assert seen == set(FOXGLOVE)
    assert bone_frames and bone_frames <= tf_frames


def test_meshio_reads_every_vtu_frame(run):
    _, out, s = run
    pvd = ET.parse(out / "frames.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    assert len(files) == s["vtu_frames"] == 4
    for i, f in enumerate(files):
        mesh = meshio.read(out / f)
        kinds = {c.type for c in mesh.cells}
        assert "triangle" in kinds
        assert kinds & {"tetra", "wedge", "hexahedron"}
        parts = np.concatenate(mesh.cell_data["part"])
        assert set(np.unique(parts)) <= {0, 1, 2, 3}
        assert {0, 1, 2} <= set(np.unique(parts))
        disp = mesh.point_data["displacement"]
        assert disp.shape == (len(mesh.points), 3)
        if i == 0:
            assert np.abs(disp).max() < 1e-12
