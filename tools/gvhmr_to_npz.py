#!/usr/bin/env python3
"""Convert GVHMR's `hmr4d_results.pt` into the motion `.npz` that hoipage bundles read.

    python3 tools/gvhmr_to_npz.py outputs/demo/myvideo/hmr4d_results.pt -o humans/person_1_motion.npz

GVHMR saves its prediction with `torch.save`, so reading it needs PyTorch (only here; hoipage
itself never does). The output holds, per video frame, SMPL-X parameters in axis-angle radians:

    global_orient (T,3)   body_pose (T,63)   betas (T,10)   transl (T,3)   [K_fullimg (T,3,3)]

By default the in-camera parameters (`smpl_params_incam`) are written: they are in the video
camera's OpenCV frame (x right, y down, z forward), which is the bundle's default `axes`
("opencv"), so they drop straight into a bundle. `--frame global` writes GVHMR's gravity-aligned
y-up world instead, which needs the camera's pose to place in a bundle (docs/bodies.md).
Everything after loading is plain numpy (`convert`), and is tested without torch.
"""

import argparse
import os
import sys
import tempfile

import numpy as np

KEYS = {"global_orient": 3, "body_pose": 63, "transl": 3}


class ConversionError(ValueError):
    """A field of the prediction is missing or has the wrong shape."""


def as_numpy(x):
    """A torch tensor, numpy array or nested list as a float64 numpy array."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def convert(pred, frame="incam"):
    """The motion arrays of a GVHMR prediction (a dict as `torch.load` returns it)."""
    key = {"incam": "smpl_params_incam", "global": "smpl_params_global"}[frame]
    if key not in pred:
        raise ConversionError(f"the prediction has no '{key}' (keys: {sorted(pred)})")
    params = pred[key]
    out = {}
    frames = None
    for name, width in KEYS.items():
        if name not in params:
            raise ConversionError(f"{key}.{name} is missing")
        a = as_numpy(params[name])
        if a.ndim != 2 or a.shape[1] != width:
            raise ConversionError(f"{key}.{name} has shape {a.shape}, expected (T, {width})")
        if frames is None:
            frames = a.shape[0]
        elif a.shape[0] != frames:
            raise ConversionError(f"{key}.{name} has {a.shape[0]} frames, {key}.global_orient {frames}")
        if not np.isfinite(a).all():
            bad = int(np.nonzero(~np.isfinite(a).all(1))[0][0])
            raise ConversionError(f"{key}.{name} frame {bad} is not finite")
        out[name] = a
    if frames == 0:
        raise ConversionError(f"{key} has no frames")
    betas = as_numpy(params.get("betas", np.zeros((frames, 10))))
    if betas.ndim == 1:
        betas = np.broadcast_to(betas, (frames, betas.shape[0])).copy()
    if betas.shape[0] != frames:
        raise ConversionError(f"{key}.betas has shape {betas.shape}, expected ({frames}, 10)")
    out["betas"] = betas
    if "K_fullimg" in pred:
        k = as_numpy(pred["K_fullimg"])
        if k.shape == (3, 3):
            k = np.broadcast_to(k, (frames, 3, 3)).copy()
        if k.shape != (frames, 3, 3):
            raise ConversionError(f"K_fullimg has shape {k.shape}, expected ({frames}, 3, 3)")
        out["K_fullimg"] = k
    return out


def write_npz(arrays, path):
    """Writes `arrays` to `path` atomically (a temporary file renamed into place)."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", help="GVHMR's hmr4d_results.pt")
    ap.add_argument("-o", "--output", required=True, help="the motion .npz to write")
    ap.add_argument("--frame", choices=["incam", "global"], default="incam")
    a = ap.parse_args(argv)
    try:
        import torch  # only needed to read the .pt file
    except ImportError:
        sys.exit("reading a .pt file needs PyTorch: pip install torch")
    pred = torch.load(a.results, map_location="cpu", weights_only=False)
    try:
        arrays = convert(pred, a.frame)
    except ConversionError as e:
        sys.exit(f"{a.results}: {e}")
    write_npz(arrays, a.output)
    print(f"wrote {a.output}: {arrays['global_orient'].shape[0]} frames", file=sys.stderr)


if __name__ == "__main__":
    main()
