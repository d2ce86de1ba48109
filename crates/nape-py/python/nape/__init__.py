"""Embed the nape neck-simulation runtime: load a baked ``.nape`` model, step it, read its
state as numpy arrays (docs/embedding.md).

>>> import nape
>>> model = nape.Model.load("flexion.nape")
>>> world = model.world()
>>> report = world.step(1 / 60)
>>> world.skin_positions().shape       # (skin vertices, 3), metres
>>> world.fe_nodes(0)                  # read-only view of the runtime's memory, no copy

Errors are Python exceptions carrying the runtime's message: ``nape.FormatError`` (not a
valid model), ``nape.ModelError`` (the runtime refuses it), ``nape.StepError`` (a step
failed), all subclasses of ``nape.NapeError``; ``OSError`` for an unreadable file,
``ValueError``/``IndexError``/``KeyError`` for bad arguments.
"""

import numpy as np

from ._nape import (  # noqa: F401  (re-exported)
    FormatError,
    Model,
    ModelError,
    NapeError,
    StepError,
    World,
    __version__,
)

__all__ = [
    "FormatError",
    "Model",
    "ModelError",
    "NapeError",
    "StepError",
    "World",
    "__version__",
    "digest_arrays",
    "python_state_digest",
]

_FNV_OFFSET = 0xCBF29CE484222325
_FNV_PRIME = 0x100000001B3
_MASK = (1 << 64) - 1


def digest_arrays(*arrays):
    """FNV-1a 64 over the little-endian bytes of every float64 value of ``arrays``, in
    order (each array in C order)."""
    h = _FNV_OFFSET
    for a in arrays:
        for byte in np.ascontiguousarray(a, dtype="<f8").tobytes():
            h = ((h ^ byte) * _FNV_PRIME) & _MASK
    return h


def python_state_digest(world):
    """The state digest of ``world`` computed in Python from the arrays it returns: skin
    vertices, then the nodes of every FE body in order, then the body poses (translation,
    quaternion w x y z). Equal to ``world.state_digest()`` (computed in Rust)."""
    fe = [world.fe_nodes(i) for i in range(world.fe_body_count)]
    return digest_arrays(world.skin_positions(), *fe, world.body_poses())
