"""nape's linear static solution equals scikit-fem's on the same tet and hex meshes (DESIGN §6).

The built `nape-skfem-bridge` binary (directory from NAPE_BIN_DIR, default target/release;
`cargo build --release --bins` builds it) writes each case: a jittered box of 6 x 3 x 3 cells
(hexes, or six Kuhn tets per cell), the paper's muscle material, clamped at x = 0, a uniform
body force rho g, and nape's displacements from its element kernels (`nape_runtime::fem`).
Here scikit-fem 12 assembles the same problem from the points and cells alone (its own
elasticity form, its own body-force load, its own Dirichlet condensation and sparse solve).

Hexes: nape integrates with 2 x 2 x 2 Gauss points; scikit-fem's `intorder=3` is the same
rule (its default for trilinear hexes is higher, which on these distorted hexes changes the
answer by far more than the tolerance; that difference is printed and checked too, so the
comparison is known to see the quadrature).
"""

import json
import os
import subprocess
from pathlib import Path

import meshio
import numpy as np
import pytest
from skfem import (
    Basis,
    ElementHex1,
    ElementQuad1,
    ElementTetP1,
    ElementVector,
    FacetBasis,
    LinearForm,
    MeshQuad,
    asm,
    condense,
    solve,
)
from skfem.io.meshio import from_meshio
from skfem.models.elasticity import linear_elasticity

ROOT = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("NAPE_BIN_DIR", ROOT / "target" / "release"))
BIN = BIN_DIR / "nape-skfem-bridge"

ELEMENTS = {"tetra": ElementTetP1, "hexahedron": ElementHex1}


@pytest.fixture(scope="module")
def bridge(tmp_path_factory):
    assert BIN.is_file(), f"{BIN} is not built: run `cargo build --release --bins`"
    out = tmp_path_factory.mktemp("skfem") / "cases.json"
    run = subprocess.run([str(BIN), str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def cases(bridge):
    return {c["name"]: c for c in bridge["cases"]}


def skfem_solution(case, intorder=None):
    points = np.array(case["points"], dtype=float)
    cells = np.array(case["cells"], dtype=np.int64)
    mesh = from_meshio(meshio.Mesh(points, [(case["cell_type"], cells)]))
    # scikit-fem keeps the points in their order (only the hexes' local numbering changes).
    assert np.array_equal(mesh.p.T, points)
    element = ElementVector(ELEMENTS[case["cell_type"]]())
    basis = Basis(mesh, element) if intorder is None else Basis(mesh, element, intorder=intorder)
    e, nu, rho = case["youngs_modulus"], case["poisson_ratio"], case["density"]
    lam = e * nu / ((1 + nu) * (1 - 2 * nu))
    mu = e / (2 * (1 + nu))
    k = asm(linear_elasticity(lam, mu), basis)
    g = case["gravity"]

    @LinearForm
    def body_force(v, w):
        return rho * (g[0] * v[0] + g[1] * v[1] + g[2] * v[2])

    f = asm(body_force, basis)
    clamped = np.nonzero(points[:, 0] == case["clamped_x"])[0]
    assert len(clamped) > 0
    u = solve(*condense(k, f, D=basis.nodal_dofs[:, clamped].ravel()))
    # basis.nodal_dofs[c, i] is the dof of component c at point i.
    return u[basis.nodal_dofs].T, f[basis.nodal_dofs].T


@pytest.mark.parametrize("name", ["tet4", "hex8"])
def test_static_solution_equals_scikit_fem(cases, name):
    case = cases[name]
    nape_u = np.array(case["displacement"])
    nape_f = np.array(case["load"])
    intorder = 3 if case["cell_type"] == "hexahedron" else None
    u, f = skfem_solution(case, intorder)
    load_diff = np.abs(f - nape_f).max() / np.abs(nape_f).max()
    diff = np.abs(u - nape_u).max() / np.abs(nape_u).max()
    print(
        f"{name}: {len(nape_u)} nodes, {len(case['cells'])} cells, largest displacement "
        f"{np.abs(nape_u).max():.6e} m; relative difference to scikit-fem: displacement "
        f"{diff:.2e}, load {load_diff:.2e}"
    )
    # The load: nape's lumped masses times g are the consistent body-force load.
    assert load_diff < 1e-12
    assert diff < 1e-10
    if case["cell_type"] == "hexahedron":
        # scikit-fem's default (higher-order) quadrature sees the distorted hexes.
        u_default, _ = skfem_solution(case)
        quad_diff = np.abs(u_default - nape_u).max() / np.abs(nape_u).max()
        print(f"{name}: with scikit-fem's default quadrature the difference is {quad_diff:.2e}")
        assert quad_diff > 1e-6


def cook_q4(n):
    """Cook's membrane with scikit-fem's plane-stress bilinear quadrilaterals (2 x 2 Gauss
    points), E = 1, nu = 1/3, the n x n mesh of equal edge divisions, clamped at x = 0, shear
    traction 1/16 on x = 48: u_y at (48, 52) and (48, 60)."""
    index = {}
    points = []
    for j in range(n + 1):
        for i in range(n + 1):
            s, r = i / n, j / n
            index[i, j] = len(points)
            points.append([48 * s, 44 * s + r * (44 - 28 * s)])
    quads = [
        [index[i, j], index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]]
        for j in range(n)
        for i in range(n)
    ]
    mesh = MeshQuad(np.array(points).T, np.array(quads).T)
    element = ElementVector(ElementQuad1())
    basis = Basis(mesh, element, intorder=3)
    e, nu = 1.0, 1.0 / 3.0
    lam = e * nu / ((1 + nu) * (1 - 2 * nu))
    mu = e / (2 * (1 + nu))
    lam_plane_stress = 2 * lam * mu / (lam + 2 * mu)
    k = asm(linear_elasticity(lam_plane_stress, mu), basis)
    edge = FacetBasis(
        mesh, element, facets=mesh.facets_satisfying(lambda x: np.isclose(x[0], 48.0)), intorder=3
    )

    @LinearForm
    def traction(v, w):
        return v[1] / 16.0

    f = asm(traction, edge)
    clamped = basis.get_dofs(lambda x: np.isclose(x[0], 0.0))
    u = solve(*condense(k, f, D=clamped))
    return u[basis.nodal_dofs[1, index[n, n // 2]]], u[basis.nodal_dofs[1, index[n, n]]]


def test_cooks_membrane_hex_slab_equals_scikit_fem_q4(bridge):
    """nape's hex slab in plane strain with the equivalent material is the plane-stress Q4."""
    for row in bridge["cook"]:
        middle, corner = cook_q4(row["n"])
        d = max(abs(row["u_y_middle"] - middle) / middle, abs(row["u_y_corner"] - corner) / corner)
        print(
            f"Cook {row['n']}x{row['n']}: nape hex slab u_y(48, 52) {row['u_y_middle']:.6f}, "
            f"scikit-fem Q4 {middle:.6f}; relative difference {d:.1e}"
        )
        assert d < 1e-10
    # The published Q4 value on the 2 x 2 mesh.
    assert abs(bridge["cook"][0]["u_y_middle"] - 11.85) < 0.006
