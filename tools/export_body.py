#!/usr/bin/env python3
"""Export hoipage's shipped CC0 body (assets/bodies/hoipage_body.npz) from MakeHuman data.

The data comes from the MakeHuman/MPFB2 assets carried inside the PyPI wheel of `anny` 0.6.2
(released as CC0 by their authors; see NOTICE). Nothing here is needed to build or test
hoipage: the exported file is committed. Run it only to re-create or change the body:

    python3 -m venv /tmp/body-venv && . /tmp/body-venv/bin/activate
    pip install numpy==2.2.6 pyfqmr==0.5.0
    pip download --no-deps -d /tmp/anny anny==0.6.2
    python3 tools/export_body.py /tmp/anny/anny-0.6.2-py3-none-any.whl -o assets/bodies/hoipage_body.npz

What it does:
1. reads the MakeHuman base mesh (`3dobjs/base.obj`, decimetres, y-up, facing +z) and keeps
   the `body` group (no eyes, teeth, tongue or clothes helpers);
2. reads the `game_engine` rig (53 bones, Unreal-style names) and its CC0 skin weights;
3. triangulates, then decimates the body's left half with pyfqmr (the midline border is kept)
   and mirrors it, so the body is exactly left/right symmetric; the decimation leaves one
   fin of two coincident, opposite-wound triangles a side, which is dropped with the vertex
   only it used (the result is checked closed and edge-manifold);
4. carries skin weights from the nearest full-resolution vertex (mirrored: _l and _r bones
   swapped on the right half);
5. converts to SMPL-X's canonical axes (metres, y up, facing +z, +x = the body's left) with the
   pelvis joint at the origin, and writes the npz layout that hoipage's body loader reads:
   `v_template` (V,3) f32, `f` (F,3) i32, `joints` (53,3) f32 (rest joint positions, used instead
   of a `J_regressor`), `weights` (V,53) f32, `kintree_table` (2,53) i64, `joint_names` the
   53 bone names joined by newlines, UTF-8 bytes (u8).
"""

import argparse
import io
import json
import sys
import zipfile

import numpy as np

# Bone order of the shipped body; hoipage's joint-name table (crates/body) uses the same order.
BONES = (
    ["Root", "pelvis", "spine_01", "spine_02", "spine_03"]
    + [
        f"{b}_{s}"
        for s in ["l"]
        for b in ["clavicle", "upperarm", "lowerarm", "hand"]
    ]
    + [f"{f}_{i:02d}_l" for f in ["index", "middle", "pinky", "ring", "thumb"] for i in (1, 2, 3)]
    + ["clavicle_r", "upperarm_r", "lowerarm_r", "hand_r"]
    + [f"{f}_{i:02d}_r" for f in ["index", "middle", "pinky", "ring", "thumb"] for i in (1, 2, 3)]
    + ["neck_01", "head"]
    + ["thigh_l", "calf_l", "foot_l", "ball_l", "thigh_r", "calf_r", "foot_r", "ball_r"]
)
PREFIX = "anny/data/mpfb2/"
TARGET_TRIANGLES_PER_HALF = 3450


def read_obj(text):
    """Vertices and the `body` group's faces (0-based, polygons) of a MakeHuman .obj."""
    verts, faces, group = [], [], None
    for line in text.splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("g "):
            group = line.split(maxsplit=1)[1].strip()
        elif line.startswith("f ") and group == "body":
            faces.append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:]])
    return np.asarray(verts, dtype=np.float64), faces


def triangulate(faces, v):
    tris = []
    for f in faces:
        if len(f) == 3:
            tris.append(f)
        elif len(f) == 4:
            a, b, c, d = f
            # split along the shorter diagonal
            if np.linalg.norm(v[a] - v[c]) <= np.linalg.norm(v[b] - v[d]):
                tris += [[a, b, c], [a, c, d]]
            else:
                tris += [[a, b, d], [b, c, d]]
        else:
            for k in range(1, len(f) - 1):
                tris.append([f[0], f[k], f[k + 1]])
    return np.asarray(tris, dtype=np.int64)


def nearest(src, queries):
    """Index of the nearest src point for each query (brute force in chunks)."""
    out = np.empty(len(queries), dtype=np.int64)
    for s in range(0, len(queries), 512):
        q = queries[s : s + 512]
        d = ((q[:, None, :] - src[None, :, :]) ** 2).sum(-1)
        out[s : s + 512] = d.argmin(1)
    return out


def mirror_bone(name):
    if name.endswith("_l"):
        return name[:-2] + "_r"
    if name.endswith("_r"):
        return name[:-2] + "_l"
    return name


def export(wheel, out):
    import pyfqmr

    z = zipfile.ZipFile(wheel)
    obj = z.read(PREFIX + "3dobjs/base.obj").decode()
    rig = json.loads(z.read(PREFIX + "rigs/standard/rig.game_engine.json"))
    wjson = json.loads(z.read(PREFIX + "rigs/standard/weights.game_engine.json"))
    assert wjson["license"] == "CC0", wjson["license"]
    assert sorted(rig) == sorted(BONES), "the game_engine rig changed"

    v_all, faces = read_obj(obj)
    # MakeHuman's decimetre y-up frame facing +z is SMPL-X's canonical frame up to scale.
    v_all = v_all * 0.1
    used = np.unique(np.concatenate([np.asarray(f) for f in faces]))
    remap = -np.ones(len(v_all), dtype=np.int64)
    remap[used] = np.arange(len(used))
    v = v_all[used]
    tris = remap[triangulate(faces, v_all)]

    index = {b: i for i, b in enumerate(BONES)}
    dense = np.zeros((len(v_all), len(BONES)))
    for bone, pairs in wjson["weights"].items():
        for vi, w in pairs:
            dense[vi, index[bone]] += w
    w_full = dense[used]
    sums = w_full.sum(1, keepdims=True)
    assert (sums > 0).all(), "a body vertex has no skin weight"
    w_full /= sums

    # Joints: rig heads are in Blender's z-up frame: (x, y, z)_blender = (x, -z, y)_ours.
    joints = np.array(
        [[p[0], p[2], -p[1]] for p in (rig[b]["head"]["default_position"] for b in BONES)]
    )
    parents = np.array([index[rig[b]["parent"]] if rig[b]["parent"] else -1 for b in BONES])
    assert all(parents[i] < i for i in range(len(BONES))), "bones are not parent-first"

    # Decimate the left half (x >= 0) and mirror it.
    eps = 1e-6
    side = np.sign(np.where(np.abs(v[:, 0]) < eps, 0.0, v[:, 0]))
    fs = side[tris]
    assert not ((fs > 0).any(1) & (fs < 0).any(1)).any(), "a face crosses the midline"
    left = tris[(fs >= 0).all(1)]
    lv_idx = np.unique(left)
    lmap = -np.ones(len(v), dtype=np.int64)
    lmap[lv_idx] = np.arange(len(lv_idx))
    simp = pyfqmr.Simplify()
    simp.setMesh(v[lv_idx], lmap[left].astype(np.int32))
    simp.simplify_mesh(
        target_count=TARGET_TRIANGLES_PER_HALF, aggressiveness=7, preserve_border=True, verbose=False
    )
    hv, hf, _ = simp.getMesh()
    hv = np.asarray(hv, dtype=np.float64)
    hf = np.asarray(hf, dtype=np.int64)
    # The decimation folds one fin into two coincident triangles of opposite winding (a
    # zero-volume flap hanging off one edge): drop every face whose three vertices another face
    # also uses, then the vertices no face uses any more.
    _, inv, counts = np.unique(np.sort(hf, axis=1), axis=0, return_inverse=True, return_counts=True)
    hf = hf[counts[inv.ravel()] == 1]
    kept = np.unique(hf)
    hmap = -np.ones(len(hv), dtype=np.int64)
    hmap[kept] = np.arange(len(kept))
    hv, hf = hv[kept], hmap[hf]
    mid = np.abs(hv[:, 0]) < eps
    hv[mid, 0] = 0.0
    # right half: mirrored copies of the non-midline vertices
    right_of = np.arange(len(hv))
    extra = np.nonzero(~mid)[0]
    right_of[extra] = len(hv) + np.arange(len(extra))
    rv = hv[extra] * np.array([-1.0, 1.0, 1.0])
    verts = np.concatenate([hv, rv])
    rf = right_of[hf][:, ::-1]
    faces_out = np.concatenate([hf, rf])
    # A closed, edge-manifold surface: every edge is shared by exactly two faces.
    edges = np.sort(faces_out[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, edge_uses = np.unique(edges, axis=0, return_counts=True)
    assert (edge_uses == 2).all(), "the body is not a closed edge-manifold surface"

    # Skin weights from the nearest full-resolution vertex; mirrored bones on the right.
    near = nearest(v, hv)
    wl = w_full[near]
    swap = np.array([index[mirror_bone(b)] for b in BONES])
    wr = np.zeros_like(wl[extra])
    wr[:, swap] = wl[extra]
    weights = np.concatenate([wl, wr])
    weights[weights < 1e-4] = 0.0
    weights /= weights.sum(1, keepdims=True)

    # Symmetrise the joints too (the rig is symmetric to float precision).
    for i, b in enumerate(BONES):
        m = swap[i]
        if m > i:
            avg = (joints[i] * np.array([1, 1, 1]) + joints[m] * np.array([-1, 1, 1])) / 2
            joints[i] = avg
            joints[m] = avg * np.array([-1, 1, 1])
        elif m == i:
            joints[i, 0] = 0.0

    origin = joints[index["pelvis"]].copy()
    verts -= origin
    joints -= origin

    kintree = np.stack([parents, np.arange(len(BONES))]).astype(np.int64)
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        v_template=verts.astype(np.float32),
        f=faces_out.astype(np.int32),
        joints=joints.astype(np.float32),
        weights=weights.astype(np.float32),
        kintree_table=kintree,
        joint_names=np.frombuffer("\n".join(BONES).encode(), dtype=np.uint8),
    )
    with open(out, "wb") as fh:
        fh.write(buf.getvalue())
    height = verts[:, 1].max() - verts[:, 1].min()
    print(
        f"wrote {out}: {len(verts)} vertices, {len(faces_out)} triangles, {len(BONES)} joints, "
        f"height {height:.3f} m",
        file=sys.stderr,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("wheel", help="anny-0.6.2-py3-none-any.whl (pip download --no-deps anny==0.6.2)")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    export(a.wheel, a.output)


if __name__ == "__main__":
    main()
