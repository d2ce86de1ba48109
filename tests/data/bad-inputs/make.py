#!/usr/bin/env python3
"""Regenerates the bad-input corpus and its README.md (run from this directory).

Each entry is (file name, bytes, expected phrase, what it is). The Rust test
crates/nape-meshio/tests/bad_inputs.rs reads README.md and checks that reading each file
fails with an error that names the file and contains the phrase.
"""
import base64
import json
import os
import struct

CASES = []


def case(name, data, phrase, what):
    if isinstance(data, str):
        data = data.encode()
    CASES.append((name, data, phrase, what))


QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"

# ---------------------------------------------------------------- OBJ
case("empty.obj", b"", "the file is empty", "a zero-byte file")
case("comments-only.obj", "# nothing here\n\n# still nothing\n", "no vertices and no faces",
     "only comments and blank lines")
case("vertices-no-faces.obj", QUAD, "no faces: the file defines 4 vertices",
     "four vertices, no `f` line")
case("face-index-too-large.obj", QUAD + "f 1 2 3\nf 1 3 9\n",
     ":6: face refers to vertex 9, but only 4 vertices are defined",
     "a face names vertex 9 of 4")
case("face-index-zero.obj", QUAD + "f 0 1 2\n", ":5: vertex index 0 (OBJ indices start at 1)",
     "OBJ indices are one-based")
case("face-negative-index-out-of-range.obj", QUAD + "f -1 -2 -7\n",
     ":5: face refers to vertex -7 (relative), but only 4 vertices are defined before it",
     "a relative index reaching before the first vertex")
case("nan-coordinate.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n",
     ':2: coordinate "nan" is not a finite number', "a NaN coordinate")
case("infinite-coordinate.obj", "v 0 0 0\nv 1 0 0\nv 0 1e999 0\nf 1 2 3\n",
     ':3: coordinate "1e999" is not a finite number', "a coordinate that overflows to infinity")
case("two-corner-face.obj", QUAD + "f 1 2\n", ":5: face has 2 corners; a polygon needs at least 3",
     "a degenerate face")
case("missing-coordinate.obj", "v 0 0\n", ":1: vertex has 2 coordinates; it needs x, y and z",
     "a vertex with two coordinates")
case("garbage-number.obj", "v 0 0 1.0.0\n", ':1: expected a number, found "1.0.0"',
     "a malformed number")
case("non-utf8-number.obj", b"v 0 0 \xff\xfe\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
     ":1: expected a number, found non-UTF-8 bytes", "non-UTF-8 bytes in a numeric field")
case("index-not-a-number.obj", QUAD + "f 1 2 x\n", ':5: expected a vertex index, found "x"',
     "a face corner that is not a number")
case("huge-index.obj", QUAD + "f 1 2 99999999999999999999\n", "is too large",
     "an index beyond 64 bits")
case("truncated-mid-vertex.obj", QUAD + "f 1 2 3 4\nv 0.5 0.2", ":6: vertex has 2 coordinates",
     "a file cut in the middle of a vertex line")
case("binary-garbage.obj", b"\x7fELF\x02\x01\x01\x00\x00\x00\x00\x00\x03\x00>\x00\x01\x00" * 4,
     ":1: not an OBJ statement", "an executable renamed to .obj")
case("not-an-obj.obj", "ply\nformat ascii 1.0\nelement vertex 3\nend_header\n0 0 0\n",
     "is this really an OBJ file?", "a PLY file renamed to .obj")
case("utf16.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".encode("utf-16"),
     "the file is UTF-16 text", "an OBJ saved as UTF-16")

# ---------------------------------------------------------------- STL


def stl_binary(tris, header=b"binary", count=None):
    out = header.ljust(80, b"\0")[:80]
    out += struct.pack("<I", len(tris) if count is None else count)
    for t in tris:
        out += struct.pack("<3f", 0, 0, 1)
        for v in t:
            out += struct.pack("<3f", *v)
        out += b"\0\0"
    return out


TRI = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
TRI2 = [(1, 0, 0), (1, 1, 0), (0, 1, 0)]
case("empty.stl", b"", "the file is empty", "a zero-byte file")
case("short-garbage.stl", b"\x01\x02garbage", "too short for a binary STL",
     "11 bytes that are neither binary nor ASCII STL")
case("binary-truncated.stl", stl_binary([TRI, TRI2])[:-30],
     "claims 2 triangles, which take 84 + 50 × 2 = 184 bytes, but the file has 154 bytes (truncated",
     "a binary STL cut 30 bytes short")
case("binary-huge-count.stl", stl_binary([TRI], count=0xFFFFFFFF),
     "claims 4294967295 triangles", "a header claiming 4 billion triangles, with one present")
case("binary-zero-triangles.stl", stl_binary([]), "binary STL with no triangles",
     "an 84-byte header and nothing else")
case("binary-nan.stl", stl_binary([[(0, 0, 0), (float("nan"), 0, 0), (0, 1, 0)]]),
     "triangle 0 (byte offset 84) has a non-finite coordinate", "a NaN corner")
case("binary-solid-header-truncated.stl", stl_binary([TRI, TRI2], header=b"solid exported")[:-7],
     "claims 2 triangles", "a binary STL whose header starts with `solid`, truncated")
ASCII_FACET = "facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n"
case("ascii-truncated.stl", "solid part\n" + ASCII_FACET + "facet normal 0 0 1\n outer loop\n  vertex 1 0 0\n",
     ":11: the file ends inside the facet that starts at line 9 (truncated file?)",
     "an ASCII STL cut inside a facet")
case("ascii-missing-endsolid.stl", "solid part\n" + ASCII_FACET,
     "the file ends before `endsolid`", "an ASCII STL without `endsolid`")
case("ascii-bad-vertex.stl", "solid part\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 2 abc\n",
     ':5: expected a number, found "abc"', "a malformed vertex coordinate")
case("ascii-two-vertex-facet.stl", "solid part\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n endloop\nendfacet\nendsolid\n",
     ":6: facet has 2 vertices; it needs at least 3", "a facet with two vertices")
case("ascii-no-facets.stl", "solid empty\nendsolid empty\n", "ASCII STL with no facets",
     "a solid with no facets")
case("ascii-nan.stl", "solid part\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex NaN 0 0\n",
     ':5: coordinate "NaN" is not a finite number', "a NaN vertex in ASCII")
case("ascii-junk-line.stl", "solid part\nhello world\n", ':2: expected `facet` or `endsolid`, found "hello"',
     "text that is not STL after `solid`")

# ---------------------------------------------------------------- PLY


def ply_header(fmt, nv, nf, vprops=("float x", "float y", "float z"),
               fprop="list uchar int vertex_indices", extra=""):
    h = f"ply\nformat {fmt} 1.0\nelement vertex {nv}\n"
    h += "".join(f"property {p}\n" for p in vprops)
    if nf is not None:
        h += f"element face {nf}\nproperty {fprop}\n"
    return (h + extra + "end_header\n").encode()


ASCII_TRI_V = "0 0 0\n1 0 0\n0 1 0\n"
case("empty.ply", b"", "the file is empty", "a zero-byte file")
case("not-ply.ply", "hello\n", ":1: not a PLY file: it does not start with `ply`", "no PLY magic")
case("header-without-end.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n",
     "invalid PLY header", "a header cut before `end_header`")
case("huge-vertex-count.ply", ply_header("ascii", 4000000000, 1) + (ASCII_TRI_V + "3 0 1 2\n").encode(),
     "the header declares 4000000000 vertices and 1 faces, which need at least",
     "a header claiming 4 billion vertices, with three present")
case("zero-property-element.ply",
     b"ply\nformat binary_little_endian 1.0\nelement junk 1000000000\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
     "element `junk` declares 1000000000 entries but no properties",
     "a billion elements that take no bytes")
bin_v = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
bin_f = struct.pack("<B3i", 3, 0, 1, 2)
case("binary-truncated.ply", ply_header("binary_little_endian", 3, 1) + bin_v[:20],
     "only 20 bytes follow the header (truncated file or wrong counts)",
     "binary vertices cut short")
case("binary-truncated-in-face-list.ply", ply_header("binary_little_endian", 3, 1) + bin_v + bin_f[:6],
     "in element `face`: the file ends inside the 1 `face` elements", "a binary face list cut short")
case("face-index-out-of-range.ply", ply_header("ascii", 3, 1) + (ASCII_TRI_V + "3 0 1 7\n").encode(),
     ":13: face 0 refers to vertex 7, but only 3 vertices are defined", "a face names vertex 7 of 3")
case("negative-index.ply", ply_header("ascii", 3, 1) + (ASCII_TRI_V + "3 0 -1 2\n").encode(),
     ":13: face 0 has an invalid vertex index -1", "a negative index")
case("nan-vertex.ply", ply_header("binary_big_endian", 3, 1) + struct.pack(">9f", 0, 0, 0, float("nan"), 0, 0, 0, 1, 0) + struct.pack(">B3i", 3, 0, 1, 2),
     "vertex 1 has a non-finite coordinate", "a NaN coordinate in big-endian binary")
case("no-face-element.ply", ply_header("ascii", 3, None) + ASCII_TRI_V.encode(),
     "the header declares no `face` element (a point cloud?)", "a point cloud")
case("no-z-property.ply", ply_header("ascii", 3, 1, vprops=("float x", "float y")) + b"0 0\n1 0\n0 1\n3 0 1 2\n",
     "the vertex element has no `z` property", "2-D vertices")
case("float-index-list.ply", ply_header("ascii", 3, 1, fprop="list uchar float vertex_indices") + (ASCII_TRI_V + "3 0 1 2\n").encode(),
     "it must be a list of integers", "face indices declared as floats")
case("ascii-garbage-number.ply", ply_header("ascii", 3, 1) + b"0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n",
     "in element `vertex`: expected a number, found \"zero\"", "a word where a number should be")
case("binary-garbage-after-magic.ply", b"ply\n" + bytes(range(256)),
     "invalid PLY header: cannot parse line", "binary garbage after the magic line")
case("no-faces.ply", ply_header("ascii", 3, 0) + ASCII_TRI_V.encode(),
     "no faces: the header declares 3 vertices and 0 faces", "vertices but no faces")
case("two-corner-face.ply", ply_header("ascii", 3, 1) + (ASCII_TRI_V + "2 0 1\n").encode(),
     ":13: face 0 has 2 corners; a polygon needs at least 3", "a two-corner face")

# ---------------------------------------------------------------- OFF
OFF_QUAD = "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
case("empty.off", b"", "the file is empty", "a zero-byte file")
case("missing-header.off", "hello world\n", ':1: expected the OFF header (`OFF`, `COFF`, `NOFF`, ...), found "hello"',
     "text without the OFF keyword")
case("truncated.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n",
     "the file ends after 2 of the 4 vertices its header declares at line 2 (truncated file or wrong counts)",
     "an OFF file cut after two vertices")
case("huge-counts.off", "OFF\n2000000000 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n",
     "the file ends after 3 of the 2000000000 vertices", "counts of two billion, three vertices present")
case("index-out-of-range.off", OFF_QUAD + "4 0 1 2 4\n",
     ":7: face refers to vertex 4, but only 4 vertices are defined (OFF indices start at 0)",
     "a face names vertex 4 (zero-based) of 4")
case("negative-index.off", OFF_QUAD + "3 0 -1 2\n", ":7: face refers to vertex -1", "a negative index")
case("nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", ':4: coordinate "nan" is not a finite number',
     "a NaN coordinate")
case("binary.off", b"OFF BINARY\n" + struct.pack(">3i", 3, 1, 0) + bytes(40), "binary OFF is not supported",
     "binary OFF")
case("no-faces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", ":2: no faces: the header declares 3 vertices and 0 faces",
     "vertices but no faces")
case("four-d.off", "4OFF\n3 1 0\n0 0 0 0\n1 0 0 0\n0 1 0 0\n3 0 1 2\n", "4-D or n-D OFF variant",
     "four-dimensional OFF")
case("short-face.off", OFF_QUAD + "4 0 1 2\n", ":7: face declares 4 corners but lists only 3",
     "a face line missing a corner")

case("binary-garbage.off", bytes(range(0, 256, 3)) * 2, ":1: expected the OFF header",
     "binary bytes in an .off file")

# ---------------------------------------------------------------- glTF
POS = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)


def data_uri(b):
    return "data:application/octet-stream;base64," + base64.b64encode(b).decode()


def gltf_doc(buffer_bytes=POS, uri=None, byte_length=None, accessors=None, views=None,
             primitive=None, nodes=None, meshes=None, **extra):
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes if nodes is not None else [{"mesh": 0, "name": "part"}],
        "meshes": meshes if meshes is not None else [{"primitives": [primitive or {"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": len(buffer_bytes) if byte_length is None else byte_length,
                     "uri": uri if uri is not None else data_uri(buffer_bytes)}],
        "bufferViews": views if views is not None else [{"buffer": 0, "byteLength": len(buffer_bytes)}],
        "accessors": accessors if accessors is not None else [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]}],
    }
    doc.update(extra)
    return json.dumps(doc, indent=1)


def glb(json_text, bin_bytes=None, version=2, length=None):
    j = json_text.encode()
    j += b" " * (-len(j) % 4)
    body = struct.pack("<I4s", len(j), b"JSON") + j
    if bin_bytes is not None:
        b = bin_bytes + b"\0" * (-len(bin_bytes) % 4)
        body += struct.pack("<I4s", len(b), b"BIN\0") + b
    total = 12 + len(body)
    return struct.pack("<4sII", b"glTF", version, total if length is None else length) + body


case("empty.gltf", b"", "the file is empty", "a zero-byte file")
case("binary-garbage.gltf", bytes(range(255, 0, -2)) * 2, ":1: invalid glTF JSON: expected value",
     "binary bytes in a .gltf file")
case("invalid-json.gltf", '{"asset": {"version": "2.0"},\n "nodes": [\n', ":3: invalid glTF JSON",
     "JSON cut short")
case("not-a-gltf-document.gltf", '{"hello": "world"}\n', "invalid glTF JSON",
     "valid JSON that is not glTF (no `asset`)")
case("missing-buffer-file.gltf", gltf_doc(uri="missing-buffer-file.bin"),
     "buffer 0: cannot read", "an external buffer that does not exist")
case("accessor-out-of-bounds.gltf",
     gltf_doc(accessors=[{"bufferView": 0, "componentType": 5126, "count": 300, "type": "VEC3"}]),
     "POSITION accessor 0 (300 elements of 12 bytes, stride 12, offset 0) needs more than the 36 bytes",
     "an accessor claiming 300 vertices in a 36-byte view")
case("buffer-view-out-of-bounds.gltf", gltf_doc(views=[{"buffer": 0, "byteOffset": 24, "byteLength": 36}]),
     "buffer view 0 (bytes 24..+36) lies outside buffer 0 of 36 bytes", "a view past the buffer end")
case("index-out-of-range.gltf",
     gltf_doc(buffer_bytes=POS + struct.pack("<3H", 0, 1, 9) + b"\0\0",
              views=[{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
              accessors=[{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                         {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
              primitive={"attributes": {"POSITION": 0}, "indices": 1}),
     "mesh 0 primitive 0 refers to vertex 9, but its POSITION accessor has only 3 vertices",
     "an index past the last vertex")
case("nan-position.gltf", gltf_doc(buffer_bytes=struct.pack("<9f", 0, 0, 0, float("nan"), 0, 0, 0, 1, 0)),
     "vertex 1 is not finite after node 0's transform", "a NaN position")
case("no-meshes.gltf", json.dumps({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{}]}),
     "no triangles (the document has no meshes)", "a scene with one empty node")
case("position-accessor-missing.gltf", gltf_doc(primitive={"attributes": {"POSITION": 5}}),
     "mesh 0 primitive 0: POSITION names accessor 5, but the file has only 1 accessors",
     "a POSITION attribute naming an accessor that does not exist")
case("bad-base64.gltf", gltf_doc(uri="data:application/octet-stream;base64,@@@@not-base64@@@@", byte_length=36),
     "buffer 0: cannot decode its data URI", "a data URI that is not base64")
case("node-cycle.gltf", gltf_doc(nodes=[{"mesh": 0, "children": [1]}, {"children": [0]}]),
     "node 0 is reached twice; the node hierarchy must be a tree", "nodes that are each other's child")
case("unsupported-required-extension.gltf",
     gltf_doc(extensionsUsed=["KHR_draco_mesh_compression"], extensionsRequired=["KHR_draco_mesh_compression"]),
     "invalid glTF document", "Draco-compressed meshes (a required extension nape cannot read)")
case("points-only.gltf", gltf_doc(primitive={"attributes": {"POSITION": 0}, "mode": 0}),
     "no triangles (1 point or line primitives were skipped)", "a point primitive only")
case("buffer-too-short.gltf", gltf_doc(byte_length=100, views=[{"buffer": 0, "byteLength": 36}]),
     "buffer 0 declares 100 bytes, but its data has only 36", "a buffer shorter than its byteLength")
case("stride-too-small.gltf", gltf_doc(views=[{"buffer": 0, "byteLength": 36, "byteStride": 4}]),
     "has a stride of 4 bytes, less than accessor 0's 12-byte elements", "overlapping vertices")
GLB_JSON = gltf_doc(uri=None).replace('"uri"', '"unused"')
GLB_DOC = json.loads(gltf_doc())
del GLB_DOC["buffers"][0]["uri"]
GLB_JSON = json.dumps(GLB_DOC)
good_glb = glb(GLB_JSON, POS)
case("truncated.glb", good_glb[:-10], f"the GLB header declares {len(good_glb)} bytes, but the file has {len(good_glb) - 10} (truncated file?)",
     "a GLB cut 10 bytes short")
case("bad-version.glb", glb(GLB_JSON, POS, version=1), "GLB version 1; only glTF 2.0 is supported",
     "a glTF 1.0 binary")
chunk = bytearray(good_glb)
struct.pack_into("<I", chunk, 12, 100000)
case("chunk-too-long.glb", bytes(chunk), "GLB chunk at byte 12 declares 100000 bytes, but only",
     "a JSON chunk longer than the file")
case("short.glb", b"glTF\x02\x00\x00", "too short for a GLB file", "seven bytes")
case("glb-missing-bin-chunk.glb", glb(GLB_JSON), "buffer 0 refers to the GLB binary chunk, but there is none",
     "a GLB whose buffer is the missing BIN chunk")

# ---------------------------------------------------------------- other
case("unknown-format.xyz", "0 0 0\n", "unknown mesh format", "an extension nape does not read")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    names = [c[0] for c in CASES]
    assert len(names) == len(set(names)), "duplicate names"
    for name, data, _, _ in CASES:
        with open(os.path.join(here, name), "wb") as f:
            f.write(data)
    lines = [
        "# Bad inputs for the mesh readers",
        "",
        "Small files that every nape mesh reader must reject with a clear error, never a panic.",
        "`crates/nape-meshio/tests/bad_inputs.rs` reads every file here with `read_mesh` (units: mm)",
        "and checks that the error message names the file and contains the expected phrase from",
        "the table below (a leading `:N:` is the line number). `make.py` regenerates the files and",
        "this table; edit it, not the files.",
        "",
        "| file | what it is | expected phrase |",
        "| --- | --- | --- |",
    ]
    for name, _, phrase, what in CASES:
        quoted = f"`` {phrase} ``" if "`" in phrase else f"`{phrase}`"
        lines.append(f"| `{name}` | {what} | {quoted} |")
    with open(os.path.join(here, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


main()
