#!/usr/bin/env python3
"""Writes a motion.glb with nape-export's layout from a pipeline output's meshes, with made-up
motion: a test fixture for the viewer (viewer/test/viewer.test.mjs), independent of
nape-export.

Layout (docs/report.md, "The viewer"): the scene's top-level nodes are `bones` (one child
node per rigid body, named by body, with its mesh, animated by translation and rotation),
`muscles`, `skin`, `skin_lbs` and `springs` (LINES); their per-frame shapes are morph
targets, one per frame, whose weights one animation named after the scene steps through.
Coordinates are glTF's: metres, +Y up, +Z the subject's front (nape's +x, +z, -y).

The motion is a flexion: everything above the base rotates about the x axis through a pivot
at the base's top, by an angle that grows with height (0 at the pivot, the whole angle at
the skull's centroid) and with time. `skin_lbs` takes each vertex's weight from the body
nearest to it, so that it differs visibly from `skin`.

    make_motion_glb.py --artifacts <OUT> --scene flexion --out motion.glb [--frames 25]
"""

import argparse
import sys
import tomllib
from pathlib import Path

import meshio
import numpy as np
import pygltflib as g

# nape (x left, y posterior, z up) to glTF (x left, y up, z anterior): a proper rotation.
TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
BONE_ROLES = {"skull", "mandible", "hyoid", "thyroid", "cricoid", "base"} | {
    f"C{i}" for i in range(1, 8)
}
MUSCLE_ROLES = {"sternocleidomastoid", "sternohyoid", "thyrohyoid", "trapezius"}


def read_obj(path):
    """Vertices (n, 3) in glTF axes and triangles (m, 3) of an OBJ file."""
    m = meshio.read(path)
    tris = [c.data for c in m.cells if c.type == "triangle"]
    if not tris:
        raise ValueError(f"{path}: no triangles")
    return (m.points[:, :3] @ TO_GLTF.T).astype(np.float32), np.vstack(tris).astype(np.uint32)


class Builder:
    """Accumulates a glTF document and its one binary buffer."""

    def __init__(self):
        self.gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="nape viewer test fixture"))
        self.blob = bytearray()

    def accessor(self, array, ctype, atype, target=None, minmax=False):
        array = np.ascontiguousarray(array)
        while len(self.blob) % 4:
            self.blob.append(0)
        view = g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=array.nbytes)
        if target is not None:
            view.target = target
        self.blob.extend(array.tobytes())
        self.gltf.bufferViews.append(view)
        acc = g.Accessor(
            bufferView=len(self.gltf.bufferViews) - 1,
            componentType=ctype,
            count=len(array),
            type=atype,
        )
        if minmax:
            flat = array.reshape(len(array), -1)
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def vec3(self, a, minmax=True):
        return self.accessor(a.astype(np.float32), g.FLOAT, g.VEC3, g.ARRAY_BUFFER, minmax)

    def mesh(self, name, verts, indices, mode, targets=None):
        """A one-primitive mesh; `targets` are per-frame displacements (f, n, 3)."""
        attrs = g.Attributes(POSITION=self.vec3(verts))
        if mode == g.TRIANGLES:
            attrs.NORMAL = self.vec3(vertex_normals(verts, indices.reshape(-1, 3)), False)
        prim = g.Primitive(
            attributes=attrs,
            indices=self.accessor(
                indices.reshape(-1).astype(np.uint32),
                g.UNSIGNED_INT,
                g.SCALAR,
                g.ELEMENT_ARRAY_BUFFER,
            ),
            mode=mode,
        )
        weights = None
        if targets is not None:
            prim.targets = [{"POSITION": self.vec3(t)} for t in targets]
            weights = [0.0] * len(targets)
        self.gltf.meshes.append(g.Mesh(name=name, primitives=[prim], weights=weights))
        return len(self.gltf.meshes) - 1

    def node(self, **kw):
        self.gltf.nodes.append(g.Node(**kw))
        return len(self.gltf.nodes) - 1


def vertex_normals(v, tris):
    n = np.zeros_like(v, dtype=np.float64)
    fn = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(length > 0, length, 1)).astype(np.float32)


def rotation_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--artifacts", type=Path, required=True, help="a nape run --out directory")
    ap.add_argument("--scene", required=True, help="the animation's name")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--frames", type=int, default=25)
    ap.add_argument("--fps", type=float, default=24.0)
    ap.add_argument("--angle", type=float, default=30.0, help="largest flexion, degrees")
    a = ap.parse_args()

    clean = a.artifacts / "clean"
    manifest = tomllib.loads((clean / "manifest.toml").read_text())
    bones, muscles = {}, {}
    for m in manifest["mesh"]:
        role, stem = m["role"], Path(m["file"]).stem
        if role in BONE_ROLES:
            bones[stem] = read_obj(clean / m["file"])
        elif role in MUSCLE_ROLES:
            muscles[stem] = read_obj(clean / m["file"])
    skin_file = a.artifacts / "fit" / "skin.obj"
    if not skin_file.exists():
        skin_file = clean / "skin.obj"
    skin = read_obj(skin_file)
    if "base" not in bones or "skull" not in bones:
        sys.exit(f"{clean / 'manifest.toml'}: needs a base and a skull")

    pivot = np.array([0.0, bones["base"][0][:, 1].max(), bones["base"][0][:, 2].mean()])
    top = bones["skull"][0].mean(axis=0)[1]

    def weight(y):
        return np.clip((y - pivot[1]) / (top - pivot[1]), 0.0, 1.0)

    angles = np.radians(a.angle) * np.sin(np.linspace(0, np.pi / 2, a.frames)) ** 2
    times = (np.arange(a.frames) / a.fps).astype(np.float32)

    def displaced(v, w):
        """Per-frame displacements (frames, n, 3) of points `v` rotated by weights `w`."""
        out = np.empty((a.frames, len(v), 3), dtype=np.float32)
        rel = v - pivot
        for f, ang in enumerate(angles):
            c, s = np.cos(ang * w), np.sin(ang * w)
            y = rel[:, 1] * c - rel[:, 2] * s
            z = rel[:, 1] * s + rel[:, 2] * c
            out[f, :, 0] = 0.0
            out[f, :, 1] = y - rel[:, 1]
            out[f, :, 2] = z - rel[:, 2]
        return out

    b = Builder()
    anim = g.Animation(name=a.scene, channels=[], samplers=[])
    t_acc = b.accessor(times, g.FLOAT, g.SCALAR, minmax=True)

    def animate(node, path, values, interpolation):
        anim.samplers.append(
            g.AnimationSampler(input=t_acc, output=values, interpolation=interpolation)
        )
        anim.channels.append(
            g.AnimationChannel(
                sampler=len(anim.samplers) - 1, target=g.AnimationChannelTarget(node=node, path=path)
            )
        )

    # One-hot weights: frame f shows target f.
    step = np.eye(a.frames, dtype=np.float32).reshape(-1)
    w_acc = b.accessor(step, g.FLOAT, g.SCALAR)

    def morphed(name, v, tris_or_lines, mode, w):
        node = b.node(name=name, mesh=b.mesh(name, v, tris_or_lines, mode, displaced(v, w)))
        animate(node, "weights", w_acc, g.ANIM_STEP)
        return node

    centroids = {}
    bone_nodes = []
    for name, (v, t) in bones.items():
        c = v.mean(axis=0)
        centroids[name] = c
        node = b.node(name=name, mesh=b.mesh(name, v, t, g.TRIANGLES))
        w = weight(c[1])
        rot, trans = [], []
        for ang in angles:
            r = rotation_x(ang * w)
            half = ang * w / 2
            rot.append([np.sin(half), 0.0, 0.0, np.cos(half)])
            trans.append(pivot - r @ pivot)
        animate(node, "rotation", b.accessor(np.array(rot, np.float32), g.FLOAT, g.VEC4), g.ANIM_LINEAR)
        animate(node, "translation", b.accessor(np.array(trans, np.float32), g.FLOAT, g.VEC3), g.ANIM_LINEAR)
        bone_nodes.append(node)

    muscle_nodes = [morphed(n, v, t, g.TRIANGLES, weight(v[:, 1])) for n, (v, t) in muscles.items()]
    sv, st = skin
    skin_node = morphed("skin", sv, st, g.TRIANGLES, weight(sv[:, 1]))
    names = list(centroids)
    cs = np.array([centroids[n] for n in names])
    nearest = np.argmin(((sv[:, None, :] - cs[None, :, :]) ** 2).sum(axis=2), axis=1)
    lbs_w = weight(cs[nearest][:, 1])
    lbs_node = morphed("skin_lbs", sv, st, g.TRIANGLES, lbs_w)
    # Springs: every 40th skin vertex to its nearest body's centroid.
    picked = np.arange(0, len(sv), 40)
    ends = np.empty((2 * len(picked), 3), dtype=np.float32)
    ends[0::2] = sv[picked]
    ends[1::2] = cs[nearest[picked]]
    ew = np.empty(2 * len(picked))
    ew[0::2] = weight(sv[picked][:, 1])
    ew[1::2] = lbs_w[picked]
    spring_node = morphed("springs", ends, np.arange(len(ends)), g.LINES, ew)

    tops = [
        b.node(name="bones", children=bone_nodes),
        b.node(name="muscles", children=muscle_nodes),
        b.node(name="skin", children=[skin_node]),
        b.node(name="skin_lbs", children=[lbs_node]),
        b.node(name="springs", children=[spring_node]),
    ]
    # The mesh nodes are named like their layer; keep the top-level names unique.
    b.gltf.nodes[skin_node].name = "skin_surface"
    b.gltf.nodes[lbs_node].name = "skin_lbs_surface"
    b.gltf.nodes[spring_node].name = "springs_lines"
    b.gltf.scenes = [g.Scene(name=a.scene, nodes=tops)]
    b.gltf.scene = 0
    b.gltf.animations = [anim]
    while len(b.blob) % 4:
        b.blob.append(0)
    b.gltf.buffers = [g.Buffer(byteLength=len(b.blob))]
    b.gltf.set_binary_blob(bytes(b.blob))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = a.out.with_name(a.out.name + ".tmp")
    b.gltf.save_binary(str(tmp))
    tmp.replace(a.out)
    print(f"{a.out}: {a.out.stat().st_size} bytes, {a.frames} frames, {len(bones)} bones, "
          f"{len(muscles)} muscles, {len(sv)} skin vertices")


if __name__ == "__main__":
    main()
