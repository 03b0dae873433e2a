"""Tests of import_reference.py on a small run folder written with the reference's keys, shapes
and dtypes (run: python3 -m pytest tools, or python3 -m unittest discover -s tools).

With HOIPAGE_BIN set (tools/test.sh sets it), the imported bundle is also loaded, aligned and
optimised by hoipage itself."""

import json
import os
import pickle
import subprocess
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import import_reference as ir  # noqa: E402

T, H, W = 3, 8, 12


def write_run(root, drop_key=None, intrinsics_shape=(T, 3, 3)):
    rng = np.random.default_rng(5)
    aff = os.path.join(root, "affordance")
    os.makedirs(os.path.join(aff, "segment_box"))
    pag = {
        "object part nodes": ["box, lid", "box, body"],
        "body part nodes": ["person 1, right hand"],
        "interaction edges": [{"nodes": ["box, lid", "person 1, right hand"], "is_rel_static": True, "is_continuous": True}],
        "interaction": "a person opens a box",
        "object states": [{"name": "box", "is_translational": False, "is_rotational": False, "description": "a box"}],
        "human states": [{"name": "person 1", "description": "a person"}],
    }
    with open(os.path.join(aff, "affordance_output.json"), "w") as f:
        json.dump(pag, f)
    n_pcd = 200
    pcd = rng.uniform(-0.2, 0.2, size=(n_pcd, 3)).astype(np.float32)
    labels = rng.integers(0, 3, size=n_pcd).astype(np.int64)  # 2 = unlabeled (P)
    with open(os.path.join(aff, "segment_box", "part_segment3d.pkl"), "wb") as f:
        pickle.dump({"object_part_labels": ["body", "lid"], "object_part_colors": np.array([[200, 80, 80], [80, 200, 80]]),
                     "object_labeling": labels}, f)
    objs = os.path.join(root, "objects")
    os.makedirs(objs)
    with open(os.path.join(objs, "box_pcd.ply"), "wb") as f:
        f.write(f"ply\nformat binary_little_endian 1.0\nelement vertex {n_pcd}\nproperty float x\nproperty float y\nproperty float z\nend_header\n".encode())
        f.write(pcd.astype("<f4").tobytes())
    with open(os.path.join(objs, "box.obj"), "w") as f:
        corners = [(x, y, z) for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (-0.2, 0.2)]
        f.write("".join(f"v {x} {y} {z}\n" for x, y, z in corners))
        f.write("o lid\nf 3 4 8\nf 3 8 7\no body\nf 1 5 6\nf 1 6 2\nf 1 2 4\nf 1 4 3\nf 5 7 8\nf 5 8 6\nf 1 3 7\nf 1 7 5\nf 2 6 8\nf 2 8 4\n")
    with open(os.path.join(objs, "box.json"), "w") as f:
        json.dump({"min": [-0.3] * 3, "max": [0.3] * 3, "dim": 4}, f)
    g = np.linspace(-0.3, 0.3, 4)
    sdf = np.max(np.abs(np.stack(np.meshgrid(g, g, g, indexing="ij"))), axis=0) - 0.2
    np.save(os.path.join(objs, "box_sdf.npy"), sdf.reshape(-1).astype(np.float32))

    proc = os.path.join(root, "gen_video", "diffusion_output-view_0_processed")
    os.makedirs(proc)
    om = np.zeros((1, T, H, W), dtype=bool)
    om[0, :, 2:6, 5:9] = True
    hm = np.zeros((1, T, H, W), dtype=bool)
    hm[0, :, :, 0:3] = True
    lid = np.zeros((T, H, W), dtype=bool)
    lid[:, 2, 5:9] = True
    body = om[0] & ~lid
    pts = lambda n: rng.normal(size=(n, 3)).astype(np.float32) * 0.1 + np.float32([0, 0, 3])  # noqa: E731
    vp = {
        "human_masks": hm,
        "object_masks": om,
        "object_names": ["box"],
        "object_part_masks": [{"lid": lid, "body": body}],
        "intrinsics": np.tile(np.array([[20.0, 0, 6], [0, 20.0, 4], [0, 0, 1]], dtype=np.float32), (T, 1, 1)).reshape(intrinsics_shape),
        "human_points": [[pts(30), pts(25), pts(0)]],
        "object_points": [[pts(10), pts(0), pts(12)]],
        "object_part_points": [{"lid": [pts(3), pts(0), pts(2)], "body": [pts(7), pts(0), pts(9)]}],
        "human_poses": [{
            "transl": np.tile(np.float32([0, 0.2, 3]), (T, 1)),
            "global_orient": np.tile(np.float32([np.pi, 0, 0]), (T, 1)),
            "betas": np.zeros((T, 10), dtype=np.float32),
            "body_pose": np.zeros((T, 69), dtype=np.float32),
            "2d_poses": np.zeros((T, 17, 3), dtype=np.float32),
        }],
    }
    if drop_key:
        del vp[drop_key]
    with open(os.path.join(proc, "video_processed.pkl"), "wb") as f:
        pickle.dump(vp, f)
    xforms = [np.diag([1.1, 1.1, 1.1, 1.0]) + np.pad(np.array([[0, 0, 0, 0.01 * j]]), ((0, 3), (0, 0))) for j in range(T)]
    with open(os.path.join(proc, "pmap_xforms.json"), "w") as f:
        json.dump({"transforms": [{"frame": j, "transform": m.reshape(-1).tolist()} for j, m in enumerate(xforms)]}, f)
    init = os.path.join(root, "init_scenes")
    os.makedirs(init)
    with open(os.path.join(init, "xforms.pkl"), "wb") as f:
        c = lambda a: np.array([[np.cos(a), 0, np.sin(a), 0], [0, 1, 0, 0], [-np.sin(a), 0, np.cos(a), 0], [0, 0, 0, 1]], dtype=np.float32)  # noqa: E731
        pickle.dump([[c(0.0)], [c(np.pi / 2)]], f)
    return vp, labels, xforms


class ImportTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.root = os.path.join(self.tmp.name, "run")
        self.out = os.path.join(self.tmp.name, "bundle")

    def tearDown(self):
        self.tmp.cleanup()

    def test_every_file_of_the_run_lands_in_the_bundle(self):
        vp, labels, xforms = write_run(self.root)
        self.assertEqual(ir.main([self.root, "-o", self.out]), 0)
        with open(os.path.join(self.out, "scene.json")) as f:
            m = json.load(f)
        self.assertEqual((m["frame_count"], m["image_size"], m["axes"]), (T, [W, H], "opencv"))
        self.assertEqual(m["objects"][0]["parts"], {"from": "point_labels"})
        self.assertEqual(m["objects"][0]["points"]["parts"], ["body", "lid"])
        lab = np.load(os.path.join(self.out, m["objects"][0]["points"]["labels"]))
        np.testing.assert_array_equal(lab, np.where(labels == 2, -1, labels))
        self.assertEqual(np.load(os.path.join(self.out, m["objects"][0]["sdf"]["path"])).shape, (4, 4, 4))
        obs = np.load(os.path.join(self.out, m["observations"]["objects"]["box"]["path"]))
        self.assertEqual(m["observations"]["objects"]["box"]["parts"], ["lid", "body"])
        off = obs["points_offsets"]
        np.testing.assert_array_equal(off, [0, 10 + 3 + 7, 20, 20 + 12 + 2 + 9])
        f0 = slice(off[0], off[1])
        np.testing.assert_array_equal(obs["points_in_object"][f0], [1] * 10 + [0] * 10)
        np.testing.assert_array_equal(obs["points_part"][f0], [-1] * 10 + [0] * 3 + [1] * 7)
        np.testing.assert_allclose(obs["points"][f0][:10], vp["object_points"][0][0])
        # pixels: the object mask (16 px), then the lid (4) and body (12) part masks, per frame
        self.assertEqual(list(np.diff(obs["pixels_offsets"])), [32] * T)
        first = obs["pixels"][0]
        self.assertEqual((first[0], first[1]), (5.0, 2.0), "pixels are [column, row]")
        person = np.load(os.path.join(self.out, m["observations"]["humans"]["person 1"]["path"]))
        np.testing.assert_array_equal(person["points_offsets"], [0, 30, 55, 55])
        self.assertEqual(len(person["pixels"]), 3 * H * 3)
        motion = np.load(os.path.join(self.out, m["humans"][0]["motion"]))
        self.assertEqual(motion["body_pose"].shape, (T, 63))
        self.assertEqual(m["humans"][0]["body_model"], {"kind": "hoipage-body"})
        al = np.load(os.path.join(self.out, "alignment.npy"))
        np.testing.assert_allclose(al, np.stack(xforms))
        rot = np.load(os.path.join(self.out, "init/rotations.npy"))
        self.assertEqual(rot.shape, (2, 1, 3, 3))
        binary = os.environ.get("HOIPAGE_BIN")
        if binary:
            for args in (["optimize", self.out, "-o", os.path.join(self.tmp.name, "res"), "--steps", "3", "-q"],
                         ["align", self.out, "--steps", "5", "-q"]):
                r = subprocess.run([binary] + args, capture_output=True, text=True)
                self.assertEqual(r.returncode, 0, f"hoipage {' '.join(args)}: {r.stderr}")
            self.assertTrue(os.path.exists(os.path.join(self.tmp.name, "res", "poses.npy")))

    def test_bad_runs_name_the_file_and_what_is_wrong(self):
        write_run(self.root, drop_key="object_points")
        with self.assertRaises(ir.ImportError_) as e:
            ir.convert(self.root, self.out, [])
        self.assertIn("video_processed.pkl", str(e.exception))
        self.assertIn("'object_points'", str(e.exception))
        self.assertFalse(os.path.exists(self.out))

    def test_wrong_intrinsics_and_an_existing_output_are_refused(self):
        write_run(self.root, intrinsics_shape=(T, 9))
        with self.assertRaises(ir.ImportError_) as e:
            ir.convert(self.root, self.out, [])
        self.assertIn("intrinsics has shape (3, 9)", str(e.exception))
        os.makedirs(self.out)
        self.assertEqual(ir.main([self.root, "-o", self.out]), 2)

    def test_ascii_ply_points_are_read(self):
        p = os.path.join(self.tmp.name, "a.ply")
        with open(p, "w") as f:
            f.write("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n1 2 3 255\n4 5 6 0\n")
        np.testing.assert_array_equal(ir.read_ply_points(p), [[1, 2, 3], [4, 5, 6]])


if __name__ == "__main__":
    unittest.main()
