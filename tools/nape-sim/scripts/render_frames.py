#!/usr/bin/env python3
"""Headless renders of nape-sim VTU frames (numpy z-buffer rasteriser, PNG by zlib).

    render_frames.py OUT.png FRAME.vtu [FRAME.vtu ...] [--view side|front]

One column per frame; rows: the physics skin (part 0), the bones (2) with the FE muscles'
boundary (1), and the LBS skin (3) when the frames carry it. All panels share the box of
the first frame's bones. Orthographic view: `side` looks along -x (y to the right, z up),
`front` along +y. Flat Lambert shading, one light from the viewer. Needs numpy and meshio
(the .venv of tests/python has both).
"""

import struct
import sys
import zlib

import meshio
import numpy as np

FACES = {  # outward faces of VTK cells, for the boundary of the FE muscles
    "tetra": [(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)],
    "hexahedron": [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)],
    "wedge": [(0, 1, 2), (3, 5, 4), (0, 3, 4, 1), (1, 4, 5, 2), (2, 5, 3, 0)],
}
COLORS = {0: (0.93, 0.76, 0.65), 1: (0.78, 0.22, 0.2), 2: (0.93, 0.92, 0.85), 3: (0.45, 0.6, 0.95)}


def triangles(mesh, parts):
    """(triangles as point index triples, part per triangle) for the chosen parts."""
    tris, tp = [], []
    for block, part in zip(mesh.cells, mesh.cell_data["part"]):
        part = np.asarray(part).ravel()
        keep = np.isin(part, parts)
        if not keep.any():
            continue
        cells = block.data[keep]
        ps = part[keep]
        if block.type == "triangle":
            tris.append(cells)
            tp.append(ps)
            continue
        faces = {}
        for c, p in zip(cells, ps):
            for f in FACES[block.type]:
                nodes = tuple(c[list(f)])
                key = tuple(sorted(nodes))
                faces[key] = None if key in faces else (nodes, p)
        for v in faces.values():
            if v is None:
                continue
            nodes, p = v
            tris.append(np.array([nodes[:3]]))
            tp.append(np.array([p]))
            if len(nodes) == 4:
                tris.append(np.array([(nodes[0], nodes[2], nodes[3])]))
                tp.append(np.array([p]))
    if not tris:
        return np.zeros((0, 3), int), np.zeros(0, int)
    return np.concatenate(tris), np.concatenate(tp)


def render(points, tris, tparts, view, box, size=360):
    img = np.ones((size, size, 3))
    depth = np.full((size, size), -np.inf)
    if view == "side":
        u, v, w = points[:, 1], points[:, 2], -points[:, 0]
    else:
        u, v, w = points[:, 0], points[:, 2], -points[:, 1]
    (u0, u1), (v0, v1) = box
    scale = (size - 20) / max(u1 - u0, v1 - v0)
    px = (u - u0) * scale + 10
    py = size - 10 - (v - v0) * scale
    a, b, c = (points[tris[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-30
    axis = np.array([1.0, 0, 0]) if view == "side" else np.array([0, 1.0, 0])
    shade = 0.25 + 0.75 * np.abs(n @ axis)
    for t, (i, j, k) in enumerate(tris):
        xs, ys = px[[i, j, k]], py[[i, j, k]]
        x0, x1 = int(max(np.floor(xs.min()), 0)), int(min(np.ceil(xs.max()), size - 1))
        y0, y1 = int(max(np.floor(ys.min()), 0)), int(min(np.ceil(ys.max()), size - 1))
        if x1 < x0 or y1 < y0:
            continue
        gx, gy = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        d = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0])
        if abs(d) < 1e-12:
            continue
        l1 = ((gx - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (gy - ys[0])) / d
        l2 = ((xs[1] - xs[0]) * (gy - ys[0]) - (gx - xs[0]) * (ys[1] - ys[0])) / d
        l0 = 1 - l1 - l2
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        if not inside.any():
            continue
        z = l0 * w[i] + l1 * w[j] + l2 * w[k]
        sub = depth[y0 : y1 + 1, x0 : x1 + 1]
        win = inside & (z > sub)
        sub[win] = z[win]
        col = np.array(COLORS[int(tparts[t])]) * shade[t]
        img[y0 : y1 + 1, x0 : x1 + 1][win] = col
    return img


def write_png(path, img):
    h, w, _ = img.shape
    raw = (np.clip(img, 0, 1) * 255).astype(np.uint8)
    data = b"".join(b"\x00" + raw[y].tobytes() for y in range(h))

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(data, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def main(argv):
    view = "side"
    if "--view" in argv:
        i = argv.index("--view")
        view = argv[i + 1]
        del argv[i : i + 2]
    out, frames = argv[0], argv[1:]
    meshes = [meshio.read(f) for f in frames]
    rows = [[0], [1, 2], [3]]
    if not any((np.concatenate([np.asarray(p).ravel() for p in m.cell_data["part"]]) == 3).any() for m in meshes):
        rows = rows[:2]
    # one box for every panel: the rest frame's bones (else its skin), with a margin
    m0 = meshes[0]

    def part_points(part):
        idx = [b.data[np.asarray(p).ravel() == part].ravel() for b, p in zip(m0.cells, m0.cell_data["part"]) if b.type == "triangle"]
        return np.unique(np.concatenate(idx)) if idx else np.zeros(0, int)

    sk = part_points(2)
    if sk.size == 0:
        sk = part_points(0)
    pts = m0.points[sk]
    u = pts[:, 1] if view == "side" else pts[:, 0]
    margin = 0.1 * (pts[:, 2].max() - pts[:, 2].min())
    box = ((u.min() - margin, u.max() + margin), (pts[:, 2].min() - margin, pts[:, 2].max() + margin))
    panels = []
    for parts in rows:
        row = []
        for m in meshes:
            tris, tp = triangles(m, parts)
            row.append(render(m.points, tris, tp, view, box))
        panels.append(np.concatenate(row, axis=1))
    write_png(out, np.concatenate(panels, axis=0))


if __name__ == "__main__":
    main(sys.argv[1:])
