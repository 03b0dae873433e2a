"""`hoipage eval BUNDLE --poses FILE` on pose files written here with numpy, as another method's
code would write them (run by tools/test.sh with HOIPAGE_BIN set; skipped without it)."""

import json
import os
import subprocess
import tempfile
import unittest

import numpy as np


def hoipage(*args):
    p = subprocess.run([os.environ["HOIPAGE_BIN"], *args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


@unittest.skipUnless(os.environ.get("HOIPAGE_BIN"), "needs HOIPAGE_BIN (tools/test.sh sets it)")
class EvalPoseFiles(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.bundle = os.path.join(cls.tmp.name, "box-push")
        code, _, err = hoipage("synth", "box-push", "-o", cls.bundle, "--clean")
        assert code == 0, err
        cls.truth = np.load(os.path.join(cls.bundle, "gt", "poses.npy"))  # (O, T, 4, 4)
        code, out, err = hoipage("eval", "--json", cls.bundle)
        assert code == 0, err
        cls.own = json.loads(out)["results"][0]["metrics"]

    def evaluate(self, path):
        code, out, err = hoipage("eval", "--json", self.bundle, "--poses", path)
        self.assertEqual(code, 0, err)
        return json.loads(out)["results"][0]["metrics"]

    def test_the_truth_written_as_npz_or_json_scores_like_the_truth(self):
        npz = os.path.join(self.tmp.name, "truth.npz")
        np.savez(npz, **{"objects/box": self.truth[0].astype(np.float32)})
        js = os.path.join(self.tmp.name, "truth.json")
        with open(js, "w") as f:
            json.dump({"objects": {"box": self.truth[0].tolist()}}, f)
        for path, tol in ((npz, 1e-4), (js, 1e-9)):
            m = self.evaluate(path)
            self.assertEqual(m["part_contact_accuracy"], self.own["part_contact_accuracy"])
            self.assertAlmostEqual(m["non_collision"], self.own["non_collision"], places=6)
            self.assertAlmostEqual(m["part_contact_distance"], self.own["part_contact_distance"], delta=tol)
            e = m["pose_errors"][0]
            self.assertLess(e["translation_max_cm"], 100 * tol)
            self.assertLess(e["rotation_sym_max_deg"], 0.05)

    def test_a_known_offset_reads_back_in_every_pose_error(self):
        shifted = self.truth[0].copy()
        shifted[:, 0, 3] += 0.04  # 4 cm along the bundle's x in every frame
        path = os.path.join(self.tmp.name, "shifted.npz")
        np.savez(path, **{"objects/box": shifted})
        e = self.evaluate(path)["pose_errors"][0]
        for key in ("translation_median_cm", "centre_median_cm", "add_median_cm"):
            self.assertAlmostEqual(e[key], 4.0, places=6, msg=key)
        self.assertAlmostEqual(e["mssd_max_cm"], 4.0, places=6)
        self.assertLess(e["rotation_sym_max_deg"], 1e-4)  # acos near 1: ~1e-6° of rounding
        self.assertEqual([p["fraction"] for p in e["pass_rates"]], [0.0, 1.0, 1.0])

    def test_a_file_naming_an_object_the_bundle_lacks_is_refused_by_name(self):
        path = os.path.join(self.tmp.name, "wrong.npz")
        np.savez(path, **{"objects/sofa": self.truth[0]})
        code, _, err = hoipage("eval", self.bundle, "--poses", path)
        self.assertEqual(code, 2)
        self.assertIn("wrong.npz", err)
        self.assertIn("objects/sofa", err)
        self.assertIn("its objects are: box", err)


if __name__ == "__main__":
    unittest.main()
