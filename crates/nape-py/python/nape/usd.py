"""Write a nape motion as USD through Pixar's ``usd-core`` (docs/export.md).

``nape-export TRAJECTORY.mcap --model MODEL.nape --out FILE.usda|FILE.usdc`` reads the
trajectory and the model, resamples them and hands this module an *exchange* file (safetensors:
``times``, ``bones.*``, ``surface.<i>.points`` / ``.indices`` and a ``nape-export`` metadata
document; crates/nape-export/src/usd.rs); this module writes the stage::

    python -m nape.usd EXCHANGE.safetensors --out FILE.usdc

The stage keeps nape's world frame (``upAxis = "Z"``, ``metersPerUnit = 1``) and puts output
frame ``k`` at time code ``k`` with ``timeCodesPerSecond = fps``:

- ``/<scene>/bones/<body>``: an Xform with time-sampled ``xformOp:translate`` (double3) and
  ``xformOp:orient`` (quatd), and its surface ``/<scene>/bones/<body>/surface`` in the body
  frame;
- ``/<scene>/muscles/<fe body>``, ``/<scene>/skin``, ``/<scene>/skin_lbs``: Meshes with
  time-sampled ``points`` (and extents);
- ``/<scene>/springs``: linear BasisCurves, two points per spring, time-sampled.

Prim names are the nape names made valid identifiers (``Tf.MakeValidIdentifier``); the nape
name is kept in the prim's ``customData["nape:name"]``. Needs ``usd-core`` and
``safetensors`` (``pip install usd-core safetensors``).
"""

import argparse
import json
import sys

import numpy as np

#: Display colours (linear RGB, opacity) of the groups, as in the glTF export.
COLOURS = {
    "bones": ((0.93, 0.92, 0.85), 1.0),
    "muscles": ((0.75, 0.2, 0.2), 1.0),
    "skin": ((0.93, 0.76, 0.65), 0.6),
    "skin_lbs": ((0.35, 0.55, 0.95), 0.5),
    "springs": ((0.2, 0.75, 0.3), 1.0),
}


class UsdExportError(Exception):
    """A missing dependency or an unusable exchange file."""


def _pxr():
    try:
        from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt  # noqa: F401
    except ImportError as e:
        raise UsdExportError(
            f"usd-core is not installed for {sys.executable} ({e}): pip install usd-core"
        ) from e
    return Gf, Sdf, Tf, Usd, UsdGeom, Vt


def read_exchange(path):
    """The exchange file's document (dict) and arrays (name -> numpy array)."""
    try:
        from safetensors import safe_open
    except ImportError as e:
        raise UsdExportError(
            f"safetensors is not installed for {sys.executable} ({e}): pip install safetensors"
        ) from e
    try:
        with safe_open(str(path), framework="np") as f:
            meta = f.metadata() or {}
            arrays = {k: f.get_tensor(k) for k in f.keys()}
    except Exception as e:  # safetensors raises its own error types
        raise UsdExportError(f"{path}: not a nape-export exchange file ({e})") from e
    if "nape-export" not in meta:
        raise UsdExportError(f"{path}: no nape-export document in the metadata")
    return json.loads(meta["nape-export"]), arrays


def _name(Tf, parent, name, used):
    """A valid, unique child identifier for a nape name."""
    base = Tf.MakeValidIdentifier(name)
    ident, i = base, 1
    while (parent, ident) in used:
        ident, i = f"{base}_{i}", i + 1
    used.add((parent, ident))
    return ident


def _colour(UsdGeom, gprim, group):
    rgb, opacity = COLOURS.get(group, ((0.8, 0.8, 0.8), 1.0))
    gprim.CreateDisplayColorAttr([rgb])
    gprim.CreateDisplayOpacityAttr([opacity])


def write_stage(doc, arrays, out):
    """Writes the stage for an exchange's document and arrays to ``out`` (.usda or .usdc)."""
    Gf, Sdf, Tf, Usd, UsdGeom, Vt = _pxr()
    times = arrays["times"]
    n = len(times)
    fps = float(doc["fps"])
    stage = Usd.Stage.CreateNew(str(out))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(n - 1, 0))
    used = set()
    root_path = "/" + _name(Tf, "", doc["scene"], used)
    root = UsdGeom.Xform.Define(stage, root_path)
    stage.SetDefaultPrim(root.GetPrim())
    if doc.get("attribution"):
        stage.GetRootLayer().documentation = doc["attribution"]

    def keep_name(prim, name):
        prim.SetCustomDataByKey("nape:name", name)

    bodies = doc["bodies"]
    if bodies:
        group = root_path + "/bones"
        UsdGeom.Xform.Define(stage, group)
        tr = arrays["bones.translation"]
        rot = arrays["bones.rotation"]
        vo = arrays["bones.vertex_offsets"]
        to = arrays["bones.triangle_offsets"]
        verts = arrays["bones.vertices"]
        tris = arrays["bones.triangles"]
        for b, name in enumerate(bodies):
            path = group + "/" + _name(Tf, group, name, used)
            xf = UsdGeom.Xform.Define(stage, path)
            keep_name(xf.GetPrim(), name)
            translate = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
            orient = xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
            for k in range(n):
                w, x, y, z = (float(c) for c in rot[k, b])
                translate.Set(Gf.Vec3d(*(float(c) for c in tr[k, b])), Usd.TimeCode(k))
                orient.Set(Gf.Quatd(w, Gf.Vec3d(x, y, z)), Usd.TimeCode(k))
            t = tris[to[b] : to[b + 1]]
            if len(t):
                mesh = UsdGeom.Mesh.Define(stage, path + "/surface")
                p = verts[vo[b] : vo[b + 1]].astype(np.float32)
                mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(p))
                mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([p.min(0), p.max(0)])))
                mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(t), 3, np.int32)))
                mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(t.astype(np.int32).ravel()))
                mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
                _colour(UsdGeom, mesh, "bones")

    for i, s in enumerate(doc["surfaces"]):
        points = arrays[f"surface.{i}.points"]
        indices = arrays[f"surface.{i}.indices"]
        if s["group"] == "muscles":
            parent = root_path + "/muscles"
            UsdGeom.Xform.Define(stage, parent)
        else:
            parent = root_path
        path = parent + "/" + _name(Tf, parent, s["name"], used)
        if s["primitive"] == "lines":
            prim = UsdGeom.BasisCurves.Define(stage, path)
            prim.CreateTypeAttr(UsdGeom.Tokens.linear)
            prim.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(indices), 2, np.int32)))
            # the springs' points are already two per segment, in segment order
        else:
            prim = UsdGeom.Mesh.Define(stage, path)
            prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(indices), 3, np.int32)))
            prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32).ravel()))
            prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        keep_name(prim.GetPrim(), s["name"])
        _colour(UsdGeom, prim, s["group"])
        pts = prim.CreatePointsAttr()
        ext = prim.CreateExtentAttr()
        for k in range(n):
            p = points[k].astype(np.float32)
            pts.Set(Vt.Vec3fArray.FromNumpy(p), Usd.TimeCode(k))
            if len(p):
                ext.Set(Vt.Vec3fArray.FromNumpy(np.stack([p.min(0), p.max(0)])), Usd.TimeCode(k))
    stage.GetRootLayer().Save()
    return stage


def main(argv=None):
    """``python -m nape.usd EXCHANGE --out FILE.usda|FILE.usdc``; exit 1 on an error."""
    ap = argparse.ArgumentParser(prog="python -m nape.usd", description=__doc__.split("\n\n")[0])
    ap.add_argument("exchange", help="the exchange file nape-export wrote (.safetensors)")
    ap.add_argument("--out", required=True, help="the USD file (.usda text or .usdc binary)")
    a = ap.parse_args(argv)
    if not a.out.endswith((".usda", ".usdc")):
        print(f"nape.usd: --out {a.out}: must end in .usda or .usdc", file=sys.stderr)
        return 2
    try:
        doc, arrays = read_exchange(a.exchange)
        write_stage(doc, arrays, a.out)
    except UsdExportError as e:
        print(f"nape.usd: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
