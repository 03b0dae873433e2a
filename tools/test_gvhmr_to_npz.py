"""Tests of the torch-free part of gvhmr_to_npz.py (run: python3 -m unittest discover -s tools)."""

import os
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import gvhmr_to_npz as g  # noqa: E402


def prediction(frames=5, betas_per_frame=True):
    rng = np.random.default_rng(3)
    params = {
        "global_orient": rng.normal(size=(frames, 3)),
        "body_pose": rng.normal(size=(frames, 63)) * 0.2,
        "transl": rng.normal(size=(frames, 3)),
        "betas": rng.normal(size=(frames, 10) if betas_per_frame else (10,)),
    }
    return {
        "smpl_params_incam": params,
        "smpl_params_global": {k: v + 1 for k, v in params.items()},
        "K_fullimg": np.eye(3),
    }


class ConvertTest(unittest.TestCase):
    def test_incam_parameters_are_written_with_the_bundle_names(self):
        p = prediction()
        out = g.convert(p)
        self.assertEqual(sorted(out), ["K_fullimg", "betas", "body_pose", "global_orient", "transl"])
        np.testing.assert_array_equal(out["body_pose"], p["smpl_params_incam"]["body_pose"])
        self.assertEqual(out["K_fullimg"].shape, (5, 3, 3))
        glob = g.convert(p, "global")
        np.testing.assert_array_equal(glob["transl"], p["smpl_params_global"]["transl"])

    def test_one_set_of_betas_is_repeated_per_frame(self):
        out = g.convert(prediction(betas_per_frame=False))
        self.assertEqual(out["betas"].shape, (5, 10))
        np.testing.assert_array_equal(out["betas"][0], out["betas"][4])

    def test_bad_fields_are_named(self):
        p = prediction()
        p["smpl_params_incam"]["body_pose"] = np.zeros((5, 60))
        with self.assertRaisesRegex(g.ConversionError, r"body_pose has shape \(5, 60\), expected \(T, 63\)"):
            g.convert(p)
        p = prediction()
        del p["smpl_params_incam"]["transl"]
        with self.assertRaisesRegex(g.ConversionError, "transl is missing"):
            g.convert(p)
        p = prediction()
        p["smpl_params_incam"]["global_orient"][2, 1] = np.nan
        with self.assertRaisesRegex(g.ConversionError, "global_orient frame 2 is not finite"):
            g.convert(p)
        with self.assertRaisesRegex(g.ConversionError, "no 'smpl_params_incam'"):
            g.convert({})

    def test_the_npz_round_trips_and_is_written_atomically(self):
        out = g.convert(prediction())
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "motion.npz")
            g.write_npz(out, path)
            self.assertEqual(os.listdir(d), ["motion.npz"])
            back = np.load(path)
            for k, v in out.items():
                np.testing.assert_array_equal(back[k], v)
                self.assertEqual(back[k].dtype, np.float64)


if __name__ == "__main__":
    unittest.main()
