"""meshio 5.3.5 reads every volume mesh nape-volume writes, with the counts its report gives.

The meshes are made by running the built `nape-volume` binary (directory from NAPE_BIN_DIR,
default target/release) on small generated surfaces: a sphere for `tet` and `extrude`, in
every VTU encoding, plus the Gmsh .msh output.
"""

import json
import math
import os
import subprocess
from pathlib import Path

import meshio
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("NAPE_BIN_DIR", ROOT / "target" / "release"))
BIN = BIN_DIR / "nape-volume"

VTK_NAMES = {"tetra": "tetra", "wedge": "wedge", "hexahedron": "hexahedron"}


def write_sphere_obj(path: Path, radius: float = 0.02, rings: int = 12, segments: int = 24):
    """A closed, outward UV sphere in metres, centred far from the origin like anatomy."""
    c = (0.05, -0.1, 1.4)
    verts = [(c[0], c[1], c[2] + radius)]
    for i in range(1, rings):
        th = math.pi * i / rings
        for j in range(segments):
            ph = 2 * math.pi * j / segments
            verts.append(
                (
                    c[0] + radius * math.sin(th) * math.cos(ph),
                    c[1] + radius * math.sin(th) * math.sin(ph),
                    c[2] + radius * math.cos(th),
                )
            )
    verts.append((c[0], c[1], c[2] - radius))

    def ring(i, j):
        return 1 + i * segments + (j % segments)

    south = len(verts) - 1
    faces = [(0, ring(0, j), ring(0, j + 1)) for j in range(segments)]
    for i in range(rings - 2):
        for j in range(segments):
            faces.append((ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)))
            faces.append((ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)))
    faces += [(south, ring(rings - 2, j + 1), ring(rings - 2, j)) for j in range(segments)]
    with open(path, "w") as f:
        for v in verts:
            f.write("v %.17g %.17g %.17g\n" % v)
        for t in faces:
            f.write("f %d %d %d\n" % tuple(i + 1 for i in t))


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    if not BIN.exists():
        pytest.fail(f"{BIN} not found: build with `cargo build --release --bins` or set NAPE_BIN_DIR")
    p = tmp_path_factory.mktemp("surface") / "sphere.obj"
    write_sphere_obj(p)
    return p


def run(args):
    r = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


def mesh_with(sphere, tmp_path, command, encoding):
    vtu = tmp_path / f"{command}-{encoding}.vtu"
    msh = tmp_path / f"{command}-{encoding}.msh"
    rep = tmp_path / f"{command}-{encoding}.json"
    extra = ["--max-volume", "200mm3"] if command == "tet" else ["--offset", "2.5mm", "--segments", "2"]
    run([command, sphere, *extra, "--encoding", encoding, "--out", vtu, "--out", msh, "--report", rep])
    return vtu, msh, json.loads(rep.read_text())


@pytest.mark.parametrize("command", ["tet", "extrude"])
@pytest.mark.parametrize("encoding", ["ascii", "base64", "raw"])
def test_meshio_reads_the_vtu_with_identical_counts(sphere, tmp_path, command, encoding):
    vtu, _, report = mesh_with(sphere, tmp_path, command, encoding)
    m = meshio.read(vtu)
    assert len(m.points) == report["nodes"]
    counts = {}
    for block in m.cells:
        counts[block.type] = counts.get(block.type, 0) + len(block.data)
    expected = {VTK_NAMES[k]: v for k, v in report["elements"].items() if k != "total" and v > 0}
    assert counts == expected
    assert sum(counts.values()) == report["elements"]["total"]
    # Cell data: one value per cell, block by block, matching the report's extremes.
    for name in ["region", "body", "volume", "min_scaled_jacobian", "aspect_ratio"]:
        assert name in m.cell_data, name
        assert [len(a) for a in m.cell_data[name]] == [len(b.data) for b in m.cells]
    vol = np.concatenate(m.cell_data["volume"])
    assert math.isclose(vol.sum(), report["volume_m3"], rel_tol=1e-9)
    assert math.isclose(vol.min(), report["min_volume_m3"], rel_tol=1e-9)
    sj = np.concatenate(m.cell_data["min_scaled_jacobian"])
    assert math.isclose(sj.min(), report["min_scaled_jacobian"], rel_tol=1e-9)
    assert sj.min() > 0
    if command == "tet":
        assert "radius_edge" in m.cell_data
        re = np.concatenate(m.cell_data["radius_edge"])
        assert math.isclose(re.max(), report["max_radius_edge"], rel_tol=1e-9)
        # The tets fill the sphere surface exactly.
        assert report["volume_relative_error"] < 1e-3
    # Node coordinates are metres, around the sphere's centre.
    assert np.allclose(m.points.mean(axis=0), [0.05, -0.1, 1.4], atol=0.01)


@pytest.mark.parametrize("command", ["tet", "extrude"])
def test_meshio_reads_the_gmsh_file(sphere, tmp_path, command):
    _, msh, report = mesh_with(sphere, tmp_path, command, "raw")
    m = meshio.read(msh)
    assert len(m.points) == report["nodes"]
    volume_counts = {}
    for block in m.cells:
        if block.type in VTK_NAMES:
            volume_counts[block.type] = volume_counts.get(block.type, 0) + len(block.data)
    expected = {k: v for k, v in report["elements"].items() if k != "total" and v > 0}
    assert volume_counts == expected
    # Physical groups: the body (3-D) and its boundary surface (2-D).
    names = set(m.field_data)
    assert {"sphere", "sphere_surface"} <= names
