#!/usr/bin/env python3
"""The synthetic suite's metrics table (docs/synth.md, "Metrics of the suite"): for every scene,
`hoipage synth` (default noise, seed 0) -> `hoipage optimize` (defaults) -> `hoipage eval --json`,
on the result and on the bundle's ground truth, printed as a Markdown table.

Usage: python3 tools/suite.py [--bin target/release/hoipage] [--out DIR] [SCENE ...]
Only the standard library is used."""

import argparse
import json
import os
import subprocess
import sys
import time


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    return p.stdout


def metrics(binary, path):
    return json.loads(run([binary, "eval", "--json", path]))["results"][0]["metrics"]


def row(scene, m, gt, seconds):
    cells = []
    for k, e in enumerate(m["pose_errors"]):
        p = [r["fraction"] for r in e["pass_rates"]]
        first = k == 0
        cells.append("| {} | {} | {:.1f}° / {:.1f}° | {:.1f} / {:.1f} cm | {:.1f} cm | {:.1f} cm | {:.2f} / {:.2f} / {:.2f} | {} |".format(
            scene if first else "", e["object"], e["rotation_sym_median_deg"], e["rotation_sym_max_deg"],
            e["translation_median_cm"], e["translation_max_cm"], e["add_s_median_cm"], e["mssd_max_cm"],
            p[0], p[1], p[2],
            "{:.2f} / {:.2f} / {:.2f} ({:.2f}), {:.1f} ({:.1f}) cm, {:.3f} ({:.3f}), {:.0f} s".format(
                *m["part_contact_accuracy"], gt["part_contact_accuracy"][0],
                m["penetration"]["max_depth_cm"], gt["penetration"]["max_depth_cm"],
                m["non_collision"], gt["non_collision"], seconds) if first else ""))
    return "\n".join(cells)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/hoipage")
    ap.add_argument("--out", default="target/suite")
    ap.add_argument("scenes", nargs="*")
    a = ap.parse_args()
    scenes = a.scenes or [l.split()[0] for l in run([a.bin, "synth", "--list"]).splitlines() if l.strip()]
    print("| scene | object | rotation mod sym. med / max | translation med / max | ADD-S med | MSSD max "
          "| pass 2°2cm / 5°5cm / 10°10cm | part contact @1/3/5 cm (truth @1), penetration max (truth), NC (truth), optimize |")
    print("|---|---|---|---|---|---|---|---|")
    for s in scenes:
        b = os.path.join(a.out, s)
        r = os.path.join(a.out, s + "-result")
        run([a.bin, "synth", s, "-o", b, "--force"])
        t0 = time.time()
        run([a.bin, "optimize", b, "-o", r, "--force", "--quiet"])
        seconds = time.time() - t0
        print(row(s, metrics(a.bin, r), metrics(a.bin, b), seconds), flush=True)


if __name__ == "__main__":
    main()
