"""tools/check_metrics.py against `hoipage eval`: every metric recomputed independently from
`eval --inputs` agrees to 1e-6 (relative) on the two shipped results (tests/data/results) and on
another method's motion for box-push (turned, shifted, a hand sunk into the box); a changed
number is caught.
Run by tools/test.sh with HOIPAGE_BIN set; skipped without it."""

import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import check_metrics  # noqa: E402


def hoipage(*args):
    p = subprocess.run([os.environ["HOIPAGE_BIN"], *args], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p.stdout


@unittest.skipUnless(os.environ.get("HOIPAGE_BIN"), "needs HOIPAGE_BIN (tools/test.sh sets it)")
class IndependentMetrics(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)

    def check(self, *eval_args):
        inputs = os.path.join(self.tmp.name, "inputs")
        theirs = json.loads(hoipage("eval", "--json", "--inputs", inputs, "--force", *eval_args))
        mine = check_metrics.metrics(inputs)
        self.assertGreater(len(mine), 40)
        bad = check_metrics.compare(mine, theirs["results"][0]["metrics"], 1e-6)
        self.assertEqual(bad, [])
        return mine, theirs

    def test_the_shipped_results_agree(self):
        results = os.path.join(HERE, "..", "tests", "data", "results")
        shipped = sorted(d for d in os.listdir(results) if os.path.isdir(os.path.join(results, d)))
        self.assertEqual(len(shipped), 2, shipped)
        for name in shipped:
            with self.subTest(result=name):
                mine, _ = self.check(os.path.join(results, name))
                self.assertIn("edges[0].per_frame", mine)
                self.assertIn("pose_errors[0].mspd_px", mine)

    def test_another_method_s_motion_agrees_and_a_changed_number_is_caught(self):
        bundle = os.path.join(self.tmp.name, "box-push")
        hoipage("synth", "box-push", "-o", bundle, "--clean")
        truth = np.load(os.path.join(bundle, "gt", "poses.npy"))[0]
        # The people as the metrics read them (synth bundles use OpenCV axes: internal = bundle).
        probe = os.path.join(self.tmp.name, "probe")
        hoipage("eval", bundle, "--inputs", probe)
        verts = np.load(os.path.join(probe, "person_0_vertices.npy"))
        parts = np.load(os.path.join(probe, "person_0_parts.npy"))
        c, s = math.cos(math.radians(4)), math.sin(math.radians(4))
        turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        moved = truth.copy()
        moved[:, :3, :3] = turn @ truth[:, :3, :3]
        moved[:, :3, 3] += [0.005, 0.0, -0.005]
        hand = parts == 1
        sunk = verts.copy()
        middle = np.load(os.path.join(probe, "object_0_points.npy")).mean(0)
        centre = truth[:, :3, :3] @ middle + truth[:, :3, 3]
        towards = centre[:, None] - verts[:, hand].mean(1, keepdims=True)
        sunk[:, hand] += 0.06 * towards / np.linalg.norm(towards, axis=-1, keepdims=True)
        motion = os.path.join(self.tmp.name, "other.npz")
        np.savez(motion, **{"objects/box": moved, "people/person 1": sunk})
        mine, theirs = self.check(bundle, "--poses", motion)
        self.assertGreater(mine["pose_errors[0].rotation_deg"][0], 3.9)
        self.assertGreater(mine["penetration.max_depth_cm"], 0.5)
        # A number off by 1e-5 is reported.
        m = theirs["results"][0]["metrics"]
        m["part_contact_distance"] *= 1 + 1e-5
        bad = check_metrics.compare(mine, m, 1e-6)
        self.assertEqual(len(bad), 1)
        self.assertTrue(bad[0].startswith("part_contact_distance"), bad)


if __name__ == "__main__":
    unittest.main()
