"""The Python reader (numpy + safetensors only) loads a baked nape model and recomputes what
the baker wrote: total mass and element volumes, checked against the stored rest volumes and
against the Rust side (the sample's `.expected.json`, and `nape-check --json`'s totals and
volumes for every model).

The models are the files in NAPE_MODELS (os.pathsep-separated, e.g. every baked model of a
CI run), else the one named by NAPE_MODEL, else the tiny model written by
`cargo run --release -p nape-format --example sample -- <path>`, which also writes
`<path>.expected.json` with the figures computed in Rust. Each model is checked on its own.
nape-check is taken from NAPE_BIN_DIR (scripts/test.sh sets it) or run through cargo.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from nape_model import (  # noqa: E402
    HEX8,
    NODES,
    TET4,
    WEDGE6,
    NapeFormatError,
    element_volumes,
    fe_mass,
    load_bytes,
    load_model,
    rigid_mass,
    skin_mass,
    total_mass,
)

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = "sample"


def _model_sources() -> list[str]:
    many = os.environ.get("NAPE_MODELS")
    if many:
        return [p for p in many.split(os.pathsep) if p]
    one = os.environ.get("NAPE_MODEL")
    return [one] if one else [SAMPLE]


def _write_sample(path: Path, *extra: str) -> None:
    subprocess.run(
        ["cargo", "run", "-q", "--release", "-p", "nape-format", "--example", "sample", "--", str(path), *extra],
        cwd=ROOT,
        check=True,
        stdout=subprocess.DEVNULL,
    )


def nape_check_report(path: Path) -> tuple[int, dict]:
    """Runs `nape-check --json` on a model: exit code and report."""
    bin_dir = os.environ.get("NAPE_BIN_DIR")
    exe = Path(bin_dir) / "nape-check" if bin_dir else None
    if exe is not None and exe.exists():
        cmd = [str(exe)]
    else:
        cmd = ["cargo", "run", "-q", "--release", "-p", "nape-check", "--"]
    out = subprocess.run([*cmd, str(path), "--json"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode in (0, 1), f"nape-check exit {out.returncode}: {out.stderr}"
    return out.returncode, json.loads(out.stdout)


@pytest.fixture(scope="module", params=_model_sources())
def model_path(request, tmp_path_factory) -> Path:
    if request.param != SAMPLE:
        return Path(request.param)
    path = tmp_path_factory.mktemp("nape") / "sample.nape"
    _write_sample(path)
    return path


@pytest.fixture(scope="module")
def expected(model_path):
    p = Path(str(model_path) + ".expected.json")
    return json.loads(p.read_text()) if p.exists() else None


@pytest.fixture(scope="module")
def model(model_path):
    return load_model(model_path)


def test_loads_with_metadata(model):
    md = model.metadata
    assert md["format"] == "nape-model"
    assert md["format_version"]["major"] == 1
    assert md["units"] == {"length": "m", "mass": "kg", "time": "s", "force": "N", "angle": "rad"}
    assert md["conventions"]["quaternion"] == "wxyz"
    nb = len(md["bodies"])
    assert model["bodies.mass"].shape == (nb,)
    assert model["bodies.inertia"].shape == (nb, 6)
    assert model["bodies.mass"].dtype == np.float64
    assert model["springs.anchors"].dtype == np.uint32
    # Unit quaternions, every index in range.
    assert np.allclose(np.linalg.norm(model["bodies.rest_rotation"], axis=1), 1.0)
    n_anchors = model["anchors.kind"].shape[0]
    assert (model["springs.anchors"] < n_anchors).all()
    assert (model["actuators.anchors"] < n_anchors).all()
    assert set(np.unique(model["fe.element_kind"])) <= {TET4, WEDGE6, HEX8}


def test_arrays_are_aligned_for_zero_copy(model_path):
    raw = model_path.read_bytes()
    n = int.from_bytes(raw[:8], "little")
    assert (8 + n) % 8 == 0
    model = load_bytes(raw)
    sizes = {"F64": 8, "U32": 4, "U8": 1}
    for name, info in model.header.items():
        if name == "__metadata__":
            continue
        offset = 8 + n + info["data_offsets"][0]
        assert offset % sizes[info["dtype"]] == 0, name


def test_total_mass(model, expected):
    m = total_mass(model)
    assert m > 0
    assert m == rigid_mass(model) + fe_mass(model) + skin_mass(model)
    if expected is not None:
        assert m == pytest.approx(expected["total_mass"], rel=1e-12)
        assert rigid_mass(model) == pytest.approx(expected["rigid_mass"], rel=1e-12)
        assert fe_mass(model) == pytest.approx(expected["fe_mass"], rel=1e-12)
        assert skin_mass(model) == pytest.approx(expected["skin_mass"], rel=1e-12)


def test_element_volumes(model, expected):
    vols = element_volumes(model)
    assert len(vols) == len(model.metadata["fe_bodies"])
    stored = model["fe.rest_volume"]
    recomputed = np.concatenate(vols) if vols else np.zeros(0)
    assert recomputed.shape == stored.shape
    assert (recomputed > 0).all()
    assert np.allclose(recomputed, stored, rtol=1e-9, atol=0)
    if expected is not None:
        for got, want in zip(vols, expected["element_volumes"]):
            assert np.allclose(got, np.array(want), rtol=1e-9, atol=0)
        kinds = model["fe.element_kind"].tolist()
        assert kinds == [k for body in expected["element_kinds"] for k in body]


def test_figures_agree_with_nape_check(model_path, model):
    """The Rust checker's totals and per-body volumes equal the numpy recomputation."""
    code, report = nape_check_report(model_path)
    assert report["readable"], report["error"]
    if model_path.name == "sample.nape":
        assert code == 0, [v for v in report["violations"]]
    totals = report["totals"]
    assert total_mass(model) == pytest.approx(totals["total_mass_kg"], rel=1e-12)
    assert rigid_mass(model) == pytest.approx(totals["rigid_mass_kg"], rel=1e-12)
    assert fe_mass(model) == pytest.approx(totals["fe_mass_kg"], rel=1e-12)
    assert skin_mass(model) == pytest.approx(totals["skin_mass_kg"], rel=1e-12, abs=0.0)
    vols = element_volumes(model)
    bodies = report["fe_bodies"]
    assert [b["name"] for b in bodies] == [f["name"] for f in model.metadata["fe_bodies"]]
    for got, body in zip(vols, bodies):
        assert body["elements"] == got.shape[0]
        if body["measured"] == got.shape[0] and got.size:
            assert got.sum() == pytest.approx(body["volume_m3"], rel=1e-9)
            assert got.min() == pytest.approx(body["min_volume_m3"], rel=1e-9)
    counts = report["counts"]
    assert counts["fe_elements"] == model["fe.element_kind"].shape[0]
    assert counts["skin_vertices"] == model["skin.vertices"].shape[0]


def test_connectivity_offsets_match_kinds(model):
    kinds = model["fe.element_kind"]
    off = model["fe.connectivity_offsets"].astype(np.int64)
    assert off[0] == 0
    assert (np.diff(off) == np.array([NODES[int(k)] for k in kinds], dtype=np.int64)).all()
    assert off[-1] == model["fe.connectivity"].shape[0]


def test_corruption_fails_the_digest(model_path):
    raw = bytearray(model_path.read_bytes())
    raw[-1] ^= 0x01
    with pytest.raises(NapeFormatError, match="digest"):
        load_bytes(bytes(raw))


def test_empty_model(tmp_path):
    """Every group empty and no scene: zero-size tensors load, and the figures are zero."""
    path = tmp_path / "empty.nape"
    _write_sample(path, "--empty")
    model = load_model(path)
    assert model.metadata["scene"] is None
    assert not any(name.startswith("scene.") for name in model.arrays)
    assert model["fe.nodes"].shape == (0, 3)
    assert model["anchors.weights"].shape == (0, 8)
    assert total_mass(model) == 0.0
    assert element_volumes(model) == []
    expected = json.loads(Path(str(path) + ".expected.json").read_text())
    assert expected["total_mass"] == 0.0
    code, report = nape_check_report(path)
    assert code == 0, report["violations"]
    assert report["totals"]["total_mass_kg"] == 0.0
