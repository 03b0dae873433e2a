"""Sets a hoipage export up in Blender: written by `hoipage export --format blend-script`.

    blender --python scene.py                             # opens Blender, scene set up
    blender -b --python scene.py -- scene.glb scene.blend  # headless: import, set up, save

It imports the glTF binary beside this script (or the .glb named after `--`), then sets what
glTF cannot carry (hoipage also writes it into the file's scene extras): the frame rate, the
frame range 0 .. T - 1 (one Blender frame per video frame), the video camera as the active
camera and the render size. A .blend after `--` saves the scene there.
"""

import os
import sys

import bpy

SETTINGS = {}


def arguments():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    glb = next((a for a in argv if a.lower().endswith((".glb", ".gltf"))), None)
    blend = next((a for a in argv if a.lower().endswith(".blend")), None)
    if glb is None:
        glb = os.path.join(os.path.dirname(os.path.abspath(__file__)), SETTINGS["glb"])
    return glb, blend


def main():
    # Debian's Blender 3.4 runs on the system numpy, and its glTF importer still uses np.bool,
    # which numpy 1.24 removed: give the alias back before importing.
    import numpy as np

    if not hasattr(np, "bool"):
        np.bool = bool
    glb, blend = arguments()
    if not os.path.isfile(glb):
        raise SystemExit(f"hoipage: no glTF file at {glb}")
    scene = bpy.context.scene
    fps = float(SETTINGS["fps"])
    # The importer puts a key at time x scene.render.fps, an integer: set it first, and play
    # back at the true rate through fps_base.
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    before = set(bpy.data.actions)
    bpy.ops.import_scene.gltf(filepath=glb)
    stretch = fps / scene.render.fps
    if abs(stretch - 1.0) > 1e-12:
        # a non-integer rate: move the imported keys onto whole frames
        for action in set(bpy.data.actions) - before:
            for curve in action.fcurves:
                for key in curve.keyframe_points:
                    key.co.x *= stretch
                    key.handle_left.x *= stretch
                    key.handle_right.x *= stretch
                curve.update()
    scene.frame_start = 0
    scene.frame_end = max(0, int(SETTINGS["frame_count"]) - 1)
    camera = bpy.data.objects.get(SETTINGS["camera"])
    if camera is not None:
        scene.camera = camera
    width, height = SETTINGS["image_size"]
    if width > 0 and height > 0:
        scene.render.resolution_x = int(width)
        scene.render.resolution_y = int(height)
        scene.render.resolution_percentage = 100
    scene.frame_set(0)
    if blend is not None:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(blend))


main()
