"""A reader for baked nape models (`.nape`) that uses numpy and safetensors only.

It follows docs/baked-format.md and none of nape's code: it checks the format name and major
version, verifies the content digest, and gives the arrays (numpy, by tensor name) and the
metadata document. `total_mass` (bodies, FE nodes and skin) and `element_volumes` recompute
figures a frontend needs from the raw arrays (volumes by Gauss quadrature of the
isoparametric maps: exact for tets, 2x2x2 points for hexes, 3x2 for wedges, VTK node order;
independent of how the baker computed `fe.rest_volume`).

    model = load_model("model.nape")
    print(total_mass(model), element_volumes(model))
"""

from __future__ import annotations

import hashlib
import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from safetensors.numpy import load as load_tensors

FORMAT_NAME = "nape-model"
SUPPORTED_MAJOR = 1
METADATA_KEY = "nape"
DIGEST_PREFIX = '{"content_sha256":"'
DIGEST_DOMAIN = b"nape-model digest v1\n"

TET4, HEX8, WEDGE6 = 10, 12, 13
NODES = {TET4: 4, WEDGE6: 6, HEX8: 8}


class NapeFormatError(ValueError):
    """The file is not a readable nape model."""


@dataclass
class NapeModel:
    """A loaded model: every tensor by name, the metadata document and its raw string."""

    arrays: dict[str, np.ndarray]
    metadata: dict
    document: str
    header: dict

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]


def _u64(n: int) -> bytes:
    return struct.pack("<Q", n)


def content_digest(document: str, header: dict, data: bytes) -> str:
    """SHA-256 of the document (its 64 digest digits zeroed) and every tensor in name order."""
    p = len(DIGEST_PREFIX)
    zeroed = (document[:p] + "0" * 64 + document[p + 64 :]).encode("utf-8")
    h = hashlib.sha256()
    h.update(DIGEST_DOMAIN)
    h.update(_u64(len(zeroed)))
    h.update(zeroed)
    names = sorted((k for k in header if k != "__metadata__"), key=lambda k: k.encode("utf-8"))
    for name in names:
        info = header[name]
        start, end = info["data_offsets"]
        raw_name = name.encode("utf-8")
        dtype = info["dtype"].encode("ascii")
        h.update(_u64(len(raw_name)) + raw_name)
        h.update(_u64(len(dtype)) + dtype)
        h.update(_u64(len(info["shape"])))
        for s in info["shape"]:
            h.update(_u64(s))
        h.update(_u64(end - start))
        h.update(data[start:end])
    return h.hexdigest()


def load_bytes(raw: bytes) -> NapeModel:
    """Parses and checks a model from the bytes of a file."""
    if len(raw) < 8:
        raise NapeFormatError(f"truncated: {len(raw)} bytes")
    (n,) = struct.unpack("<Q", raw[:8])
    if n > 64 * 1024 * 1024 or 8 + n > len(raw):
        raise NapeFormatError(f"bad header length {n} for a {len(raw)}-byte file")
    header = json.loads(raw[8 : 8 + n].decode("utf-8"))
    try:
        document = header["__metadata__"][METADATA_KEY]
    except (KeyError, TypeError) as e:
        raise NapeFormatError("no __metadata__ entry 'nape'") from e
    metadata = json.loads(document)
    if metadata.get("format") != FORMAT_NAME:
        raise NapeFormatError(f"not a nape model: format {metadata.get('format')!r}")
    version = metadata["format_version"]
    if version["major"] != SUPPORTED_MAJOR:
        raise NapeFormatError(
            f"format version {version['major']}.{version['minor']} is not readable "
            f"(this reader reads {SUPPORTED_MAJOR}.x)"
        )
    if not document.startswith(DIGEST_PREFIX):
        raise NapeFormatError("the document does not start with the digest")
    stored = metadata["content_sha256"]
    computed = content_digest(document, header, raw[8 + n :])
    if computed != stored:
        raise NapeFormatError(f"content digest mismatch: file {stored}, content {computed}")
    arrays = load_tensors(raw)
    return NapeModel(arrays=arrays, metadata=metadata, document=document, header=header)


def load_model(path: str | Path) -> NapeModel:
    """Loads and checks a `.nape` file."""
    return load_bytes(Path(path).read_bytes())


def total_mass(model: NapeModel) -> float:
    """Everything that has mass, kg: rigid body masses, FE lumped node masses and the skin's
    point masses (static skin vertices have mass 0)."""
    return rigid_mass(model) + fe_mass(model) + skin_mass(model)


def rigid_mass(model: NapeModel) -> float:
    """Sum of the rigid bodies' masses, kg."""
    return float(model["bodies.mass"].sum())


def fe_mass(model: NapeModel) -> float:
    """Sum of the FE bodies' lumped node masses, kg."""
    return float(model["fe.node_masses"].sum())


def skin_mass(model: NapeModel) -> float:
    """Sum of the skin's point masses, kg."""
    return float(model["skin.vertex_masses"].sum())


_G = 0.5 / np.sqrt(3.0)
_LINE = np.array([0.5 - _G, 0.5 + _G])  # 2-point Gauss on [0, 1], weights 1/2


def _hex_volumes(x: np.ndarray) -> np.ndarray:
    """x: (E, 8, 3) in VTK order; trilinear map on [0, 1]^3, 2x2x2 Gauss."""
    corners = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        dtype=float,
    )
    vol = np.zeros(x.shape[0])
    for u in _LINE:
        for v in _LINE:
            for w in _LINE:
                p = np.array([u, v, w])
                # dN_i/dp_k for N_i = prod_k (c_ik p_k + (1 - c_ik)(1 - p_k))
                f = corners * p + (1 - corners) * (1 - p)  # (8, 3)
                s = 2 * corners - 1  # derivative of each factor
                d = np.empty((8, 3))
                for k in range(3):
                    others = [j for j in range(3) if j != k]
                    d[:, k] = s[:, k] * f[:, others[0]] * f[:, others[1]]
                jac = np.einsum("eic,ik->eck", x, d)  # (E, 3, 3): column k = dx/dp_k
                vol += np.linalg.det(jac) / 8.0
    return vol


def _wedge_volumes(x: np.ndarray) -> np.ndarray:
    """x: (E, 6, 3) in VTK order; 3-point triangle x 2-point line Gauss. VTK winds the first
    triangle away from the second, so the map's Jacobian is negative for a valid wedge."""
    tri = [(1 / 6, 1 / 6), (2 / 3, 1 / 6), (1 / 6, 2 / 3)]  # weights 1/6 (area 1/2)
    vol = np.zeros(x.shape[0])
    for r, s in tri:
        for t in _LINE:
            d = np.array(
                [
                    [-(1 - t), -(1 - t), -(1 - r - s)],
                    [1 - t, 0, -r],
                    [0, 1 - t, -s],
                    [-t, -t, 1 - r - s],
                    [t, 0, r],
                    [0, t, s],
                ]
            )
            jac = np.einsum("eic,ik->eck", x, d)
            vol += np.linalg.det(jac) * (1 / 6) * 0.5
    return -vol


def _tet_volumes(x: np.ndarray) -> np.ndarray:
    """x: (E, 4, 3); positive when (x1-x0) x (x2-x0) . (x3-x0) > 0."""
    jac = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=-1)
    return np.linalg.det(jac) / 6.0


def element_volumes(model: NapeModel) -> list[np.ndarray]:
    """Signed rest volume of every element, m^3, one array per FE body in element order,
    recomputed from `fe.nodes` and the connectivity (positive for valid elements)."""
    nodes = model["fe.nodes"]
    node_off = model["fe.body_node_offsets"].astype(np.int64)
    elem_off = model["fe.body_element_offsets"].astype(np.int64)
    kinds = model["fe.element_kind"]
    conn = model["fe.connectivity"].astype(np.int64)
    conn_off = model["fe.connectivity_offsets"].astype(np.int64)
    out = []
    for f in range(len(node_off) - 1):
        body_nodes = nodes[node_off[f] : node_off[f + 1]]
        e0, e1 = elem_off[f], elem_off[f + 1]
        vol = np.zeros(e1 - e0)
        for kind, fn in ((TET4, _tet_volumes), (WEDGE6, _wedge_volumes), (HEX8, _hex_volumes)):
            idx = np.nonzero(kinds[e0:e1] == kind)[0]
            if idx.size == 0:
                continue
            starts = conn_off[e0 + idx]
            local = conn[starts[:, None] + np.arange(NODES[kind])[None, :]]
            vol[idx] = fn(body_nodes[local])
        out.append(vol)
    return out
