#!/usr/bin/env python3
"""Turn a run folder of the HOI-PAGE reference pipeline into a hoipage bundle (docs/bundle.md).

Usage:
    python3 tools/import_reference.py RUN_DIR -o BUNDLE [--objects DIR ...] [--smplx SMPLX_NEUTRAL.npz]

Reads (the reference pipeline's run folder, docs/reference.md §1):
    affordance/affordance_output.json                the PAG
    affordance/segment_<obj>/part_segment3d.pkl      part label per pcd point (P = unlabeled)
    gen_video/*_processed/video_processed.pkl        masks, MoGe points, intrinsics, GVHMR poses
    gen_video/*_processed/pmap_xforms.json           point-map alignment (if fit_humans ran)
    init_scenes/xforms.pkl                           rotation candidates (if present)
and, per object, from RUN_DIR or an --objects folder: <obj>.obj (or .glb/.gltf/.ply),
<obj>_pcd.ply, <obj>.json + <obj>_sdf.npy.

Needs numpy only: the pickles hold numpy arrays, lists and dicts. Torch checkpoints (.pth) are
not read; without pmap_xforms.json the bundle has no alignment (run `hoipage align`).

Writes a bundle in OpenCV axes (GVHMR's in-camera frame): lifted observations in the point-map
frame, the alignment, object points with their labels, the SDF, and each person as GVHMR motion
parameters for SMPL-X (--smplx, the user's own licensed file) or for hoipage's shipped body.
"""

import argparse
import json
import os
import pickle
import shutil
import sys
import tempfile

import numpy as np


class ImportError_(Exception):
    """A problem with the run folder, naming the file and what was expected."""


def fail(path, message):
    raise ImportError_(f"{path}: {message}")


def find_one(run_dir, pattern_dir, name, required=True):
    """The file `name` inside run_dir/pattern_dir* (first match, sorted)."""
    hits = []
    for root, _dirs, files in os.walk(run_dir):
        rel = os.path.relpath(root, run_dir)
        if (pattern_dir is None or rel.split(os.sep)[0].startswith(pattern_dir)) and name in files:
            hits.append(os.path.join(root, name))
    hits.sort()
    if not hits and required:
        fail(os.path.join(run_dir, pattern_dir or "", name), "not found in the run folder")
    return hits[0] if hits else None


def load_pickle(path):
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except ModuleNotFoundError as e:
        fail(path, f"the pickle needs the Python module {e.name!r}; only numpy is available here")
    except Exception as e:  # noqa: BLE001 - any unpickling problem is reported with the file
        fail(path, f"cannot read the pickle: {e}")


def read_ply_points(path):
    """x, y, z of every vertex of an ASCII or binary little-endian PLY, as (N, 3) float64."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        fail(path, "not a PLY file")
    header = data[:end].decode("ascii", "replace").splitlines()
    body = data[data.index(b"\n", end) + 1:]
    fmt, count, props, in_vertex = None, 0, [], False
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            in_vertex = w[1] == "vertex"
            if in_vertex:
                count = int(w[2])
        elif w[0] == "property" and in_vertex:
            if w[1] == "list":
                fail(path, "list properties on vertices are not supported")
            props.append((w[2], w[1]))
    types = {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8", "uchar": "u1",
             "uint8": "u1", "char": "i1", "int8": "i1", "short": "<i2", "int16": "<i2", "ushort": "<u2",
             "uint16": "<u2", "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4"}
    names = [p[0] for p in props]
    if not all(n in names for n in "xyz"):
        fail(path, f"vertex properties {names}; expected x, y and z")
    if fmt == "ascii":
        rows = body.decode("ascii", "replace").split("\n")[:count]
        table = np.array([[float(v) for v in r.split()[: len(props)]] for r in rows], dtype=np.float64)
        if table.shape != (count, len(props)):
            fail(path, f"expected {count} vertex rows of {len(props)} values")
        return table[:, [names.index(n) for n in "xyz"]]
    if fmt == "binary_little_endian":
        try:
            dtype = np.dtype([(n, types[t]) for n, t in props])
        except KeyError as e:
            fail(path, f"unknown property type {e}")
        table = np.frombuffer(body, dtype=dtype, count=count)
        return np.stack([table[n].astype(np.float64) for n in "xyz"], axis=1)
    fail(path, f"format {fmt!r}; expected ascii or binary_little_endian")


def ragged(per_frame, width, dtype):
    """Flat rows and (T+1,) offsets from a list over frames of (n, width) arrays."""
    offsets = [0]
    rows = []
    for a in per_frame:
        a = np.asarray(a, dtype=np.float64).reshape(-1, width)
        rows.append(a)
        offsets.append(offsets[-1] + len(a))
    flat = np.concatenate(rows, axis=0) if rows else np.zeros((0, width))
    return flat.astype(dtype), np.asarray(offsets, dtype=np.int64)


def mask_pixels(mask):
    """[column, row] of the set pixels of an (H, W) mask."""
    rows, cols = np.nonzero(np.asarray(mask))
    return np.stack([cols, rows], axis=1).astype(np.float32)


def check_frames(path, key, arr, frames):
    if len(arr) != frames:
        fail(path, f"{key} has {len(arr)} frames; expected {frames} like human_masks/object_masks")


def object_file(dirs, name, suffixes):
    for d in dirs:
        for s in suffixes:
            p = os.path.join(d, name + s)
            if os.path.isfile(p):
                return p
    return None


def convert(run_dir, out_dir, object_dirs, smplx=None, fps=8.0):
    """Writes the bundle into out_dir (a new folder) and returns the manifest as a dict."""
    pag_path = find_one(run_dir, "affordance", "affordance_output.json")
    with open(pag_path) as f:
        pag = json.load(f)
    people = [h["name"] for h in pag.get("human states", [])]
    vp_path = find_one(run_dir, "gen_video", "video_processed.pkl")
    vp = load_pickle(vp_path)
    for key in ["human_masks", "object_masks", "object_names", "object_part_masks", "intrinsics",
                "human_points", "object_points", "object_part_points", "human_poses"]:
        if key not in vp:
            fail(vp_path, f"has no key {key!r}")
    object_masks = np.asarray(vp["object_masks"], dtype=bool)
    human_masks = np.asarray(vp["human_masks"], dtype=bool)
    if object_masks.ndim != 4:
        fail(vp_path, f"object_masks has shape {object_masks.shape}; expected (O, T, H, W)")
    _, frames, height, width = object_masks.shape
    if human_masks.ndim != 4 or human_masks.shape[1:] != (frames, height, width):
        fail(vp_path, f"human_masks has shape {human_masks.shape}; expected (H_n, {frames}, {height}, {width})")
    names = list(vp["object_names"])
    if len(names) != object_masks.shape[0]:
        fail(vp_path, f"object_names lists {len(names)} objects but object_masks has {object_masks.shape[0]}")
    pag_parts = {}
    for node in pag.get("object part nodes", []):
        obj, _, part = node.partition(",")
        pag_parts.setdefault(obj.strip(), []).append(part.strip())
    for n in names:
        if n not in pag_parts:
            fail(vp_path, f"object_names has {n!r}, which the PAG {pag_path} does not name")
    intrinsics = np.asarray(vp["intrinsics"], dtype=np.float64)
    if intrinsics.shape != (frames, 3, 3):
        fail(vp_path, f"intrinsics has shape {intrinsics.shape}; expected ({frames}, 3, 3) in pixels")
    if len(vp["human_poses"]) > len(people):
        fail(vp_path, f"human_poses has {len(vp['human_poses'])} people but the PAG names {len(people)}")

    os.makedirs(out_dir)
    for sub in ["camera", "objects", "humans", "observed", "init"]:
        os.makedirs(os.path.join(out_dir, sub))
    shutil.copyfile(pag_path, os.path.join(out_dir, "pag.json"))
    np.save(os.path.join(out_dir, "camera/intrinsics.npy"), intrinsics.astype(np.float32))

    # Objects: mesh, pcd points with part labels, SDF.
    dirs = list(object_dirs) + [run_dir, os.path.join(run_dir, "objects")]
    objects = []
    observations = {"objects": {}, "humans": {}}
    for o, name in enumerate(names):
        mesh = object_file(dirs, name, [".obj", ".glb", ".gltf", ".ply"])
        if mesh is None:
            fail(os.path.join(dirs[0] if dirs else run_dir, name + ".obj"),
                 f"no mesh for the object {name!r} (give its folder with --objects)")
        stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
        ext = os.path.splitext(mesh)[1]
        shutil.copyfile(mesh, os.path.join(out_dir, f"objects/{stem}{ext}"))
        entry = {"name": name, "mesh": f"objects/{stem}{ext}"}
        pcd = object_file(dirs, name + "_pcd", [".ply"])
        seg_path = object_file([os.path.join(run_dir, "affordance", f"segment_{name}")], "part_segment3d", [".pkl"]) or None
        if pcd is not None:
            points = read_ply_points(pcd)
            np.save(os.path.join(out_dir, f"objects/{stem}_points.npy"), points.astype(np.float32))
            entry["points"] = {"positions": f"objects/{stem}_points.npy"}
            if seg_path is not None:
                seg = load_pickle(seg_path)
                labels = np.asarray(seg["object_labeling"], dtype=np.int64)
                part_names = list(seg["object_part_labels"])
                if labels.shape != (len(points),):
                    fail(seg_path, f"object_labeling has shape {labels.shape}; expected ({len(points)},), one per point of {pcd}")
                bad = [p for p in part_names if p not in pag_parts[name]]
                if bad:
                    fail(seg_path, f"object_part_labels has {bad[0]!r}, not a part of {name!r} in the PAG")
                if labels.min(initial=0) < 0 or labels.max(initial=0) > len(part_names):
                    fail(seg_path, f"object_labeling values must be 0..{len(part_names)} ({len(part_names)} = unlabeled)")
                labels = np.where(labels == len(part_names), -1, labels)
                np.save(os.path.join(out_dir, f"objects/{stem}_point_labels.npy"), labels)
                entry["points"].update({"labels": f"objects/{stem}_point_labels.npy", "parts": part_names})
                entry["parts"] = {"from": "point_labels"}
        if "parts" not in entry:
            entry["parts"] = {"from": "names"}
        meta = object_file(dirs, name, [".json"])
        sdf = object_file(dirs, name + "_sdf", [".npy"])
        if meta is not None and sdf is not None:
            with open(meta) as f:
                m = json.load(f)
            grid = np.load(sdf, allow_pickle=False)
            dim = int(m.get("dim", round(grid.size ** (1 / 3))))
            if grid.size != dim ** 3:
                fail(sdf, f"holds {grid.size} values; expected dim³ = {dim ** 3} from {meta}")
            np.save(os.path.join(out_dir, f"objects/{stem}_sdf.npy"), grid.reshape(dim, dim, dim).astype(np.float32))
            entry["sdf"] = {"path": f"objects/{stem}_sdf.npy", "min": [float(v) for v in m["min"]],
                            "max": [float(v) for v in m["max"]]}
        objects.append(entry)

        # Lifted observations: object-level rows, then part-only rows (flag 0).
        key = f"object_points[{o}]"
        check_frames(vp_path, key, vp["object_points"][o], frames)
        part_masks = vp["object_part_masks"][o]
        part_points = vp["object_part_points"][o]
        parts = [p for p in pag_parts[name] if p in part_masks or p in part_points]
        bad = [p for p in list(part_masks) + list(part_points) if p not in pag_parts[name]]
        if bad:
            fail(vp_path, f"object_part_masks/points of {name!r} name the part {bad[0]!r}, which the PAG does not have")
        pts_rows, pts_part, pts_in, pts_off = [], [], [], [0]
        pix_rows, pix_part, pix_in, pix_off = [], [], [], [0]
        for t in range(frames):
            rows = [np.asarray(vp["object_points"][o][t], dtype=np.float64).reshape(-1, 3)]
            part = [np.full(len(rows[0]), -1)]
            inside = [np.ones(len(rows[0]))]
            px = [mask_pixels(object_masks[o, t])]
            pxp = [np.full(len(px[0]), -1)]
            pxi = [np.ones(len(px[0]))]
            for k, p in enumerate(parts):
                if p in part_points:
                    check_frames(vp_path, f"object_part_points[{o}][{p!r}]", part_points[p], frames)
                    a = np.asarray(part_points[p][t], dtype=np.float64).reshape(-1, 3)
                    rows.append(a)
                    part.append(np.full(len(a), k))
                    inside.append(np.zeros(len(a)))
                if p in part_masks:
                    m = np.asarray(part_masks[p])
                    if m.shape != (frames, height, width):
                        fail(vp_path, f"object_part_masks[{o}][{p!r}] has shape {m.shape}; expected ({frames}, {height}, {width})")
                    a = mask_pixels(m[t])
                    px.append(a)
                    pxp.append(np.full(len(a), k))
                    pxi.append(np.zeros(len(a)))
            for dst, src in [(pts_rows, rows), (pts_part, part), (pts_in, inside), (pix_rows, px),
                             (pix_part, pxp), (pix_in, pxi)]:
                dst.extend(src)
            pts_off.append(pts_off[-1] + sum(len(r) for r in rows))
            pix_off.append(pix_off[-1] + sum(len(r) for r in px))
        if not np.all(np.isfinite(np.concatenate(pts_rows))):
            fail(vp_path, f"object_points of {name!r} hold non-finite values")
        np.savez_compressed(
            os.path.join(out_dir, f"observed/{stem}.npz"),
            points=np.concatenate(pts_rows).astype(np.float32),
            points_offsets=np.asarray(pts_off, dtype=np.int64),
            points_part=np.concatenate(pts_part).astype(np.int16),
            points_in_object=np.concatenate(pts_in).astype(np.int8),
            pixels=np.concatenate(pix_rows).astype(np.float32).reshape(-1, 2),
            pixels_offsets=np.asarray(pix_off, dtype=np.int64),
            pixels_part=np.concatenate(pix_part).astype(np.int16),
            pixels_in_object=np.concatenate(pix_in).astype(np.int8),
        )
        observations["objects"][name] = {"path": f"observed/{stem}.npz", "parts": parts}

    # People: GVHMR parameters as motion files, lifted points and mask pixels.
    humans = []
    for h, person in enumerate(people):
        stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in person)
        if h < len(vp["human_poses"]):
            poses = vp["human_poses"][h]
            motion = {}
            for key, width_ in [("global_orient", 3), ("transl", 3), ("betas", 10)]:
                if key not in poses:
                    fail(vp_path, f"human_poses[{h}] has no {key!r}")
                a = np.asarray(poses[key], dtype=np.float64)
                if a.shape != (frames, width_):
                    fail(vp_path, f"human_poses[{h}][{key!r}] has shape {a.shape}; expected ({frames}, {width_})")
                motion[key] = a
            body = np.asarray(poses.get("body_pose"), dtype=np.float64)
            if body.ndim != 2 or body.shape[0] != frames or body.shape[1] < 63:
                fail(vp_path, f"human_poses[{h}]['body_pose'] has shape {body.shape}; expected ({frames}, ≥63)")
            motion["body_pose"] = body[:, :63]
            np.savez(os.path.join(out_dir, f"humans/{stem}_motion.npz"), **motion)
            model = {"kind": "smplx", "path": os.path.abspath(smplx)} if smplx else {"kind": "hoipage-body"}
            humans.append({"name": person, "body_model": model, "motion": f"humans/{stem}_motion.npz"})
        if h < len(vp["human_points"]):
            check_frames(vp_path, f"human_points[{h}]", vp["human_points"][h], frames)
            pts, off = ragged(vp["human_points"][h], 3, np.float32)
            pix, pix_off = ragged([mask_pixels(human_masks[h, t]) for t in range(frames)], 2, np.float32)
            np.savez_compressed(os.path.join(out_dir, f"observed/{stem}.npz"), points=pts, points_offsets=off,
                                pixels=pix, pixels_offsets=pix_off)
            observations["humans"][person] = {"path": f"observed/{stem}.npz"}

    manifest = {
        "hoipage_bundle": 1,
        "name": f"imported from {os.path.basename(os.path.normpath(run_dir))}",
        "frame_count": int(frames),
        "fps": fps,
        "image_size": [int(width), int(height)],
        "axes": "opencv",
        "pag": "pag.json",
        "camera": {"intrinsics": "camera/intrinsics.npy"},
        "objects": objects,
        "humans": humans,
        "observations": observations,
    }
    xf_path = find_one(run_dir, "gen_video", "pmap_xforms.json", required=False)
    if xf_path is not None:
        with open(xf_path) as f:
            xf = json.load(f)
        mats = np.tile(np.eye(4), (frames, 1, 1))
        seen = set()
        for item in xf.get("transforms", []):
            j = int(item["frame"])
            m = np.asarray(item["transform"], dtype=np.float64)
            if not 0 <= j < frames or m.size != 16:
                fail(xf_path, f"transform of frame {j} must be 16 numbers for a frame in 0..{frames - 1}")
            mats[j] = m.reshape(4, 4)
            seen.add(j)
        if len(seen) != frames:
            fail(xf_path, f"has transforms for {len(seen)} of {frames} frames")
        np.save(os.path.join(out_dir, "alignment.npy"), mats)
        manifest["alignment"] = "alignment.npy"
    init_path = find_one(run_dir, "init_scenes", "xforms.pkl", required=False)
    if init_path is not None:
        cands = load_pickle(init_path)
        rots = np.asarray([[np.asarray(m, dtype=np.float64)[:3, :3] for m in c] for c in cands])
        if rots.ndim != 4 or rots.shape[1] != len(names):
            fail(init_path, f"expected a list over candidates of {len(names)} 4×4 matrices")
        np.save(os.path.join(out_dir, "init/rotations.npy"), rots)
        manifest["init"] = {"rotations": "init/rotations.npy"}
    with open(os.path.join(out_dir, "scene.json"), "w") as f:
        json.dump(manifest, f, indent=2)
        f.write("\n")
    return manifest


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="a run folder of the reference pipeline")
    ap.add_argument("-o", "--output", required=True, help="the bundle folder to write (must not exist)")
    ap.add_argument("--objects", action="append", default=[], help="a folder with <obj>.obj, <obj>_pcd.ply, <obj>.json, <obj>_sdf.npy")
    ap.add_argument("--smplx", help="your SMPL-X model file (SMPLX_NEUTRAL.npz); without it people use hoipage's shipped body")
    ap.add_argument("--fps", type=float, default=8.0, help="frames per second of the video (the reference saves 8)")
    args = ap.parse_args(argv)
    if os.path.exists(args.output):
        print(f"import_reference: {args.output} exists; give a new folder", file=sys.stderr)
        return 2
    parent = os.path.dirname(os.path.abspath(args.output))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".import-", dir=parent)
    try:
        manifest = convert(args.run_dir, os.path.join(tmp, "b"), args.objects, args.smplx, args.fps)
        os.rename(os.path.join(tmp, "b"), args.output)
    except ImportError_ as e:
        print(f"import_reference: error: {e}", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"wrote {args.output}: {len(manifest['objects'])} object(s), {len(manifest['humans'])} person(s), "
          f"{manifest['frame_count']} frames{', with alignment' if 'alignment' in manifest else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
