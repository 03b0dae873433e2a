"""Measures a hoipage glTF export inside Blender, for tests/blender.rs (issue: a real client).

Run after the scene script `hoipage export --format blend-script` wrote, which imports the
.glb and sets the scene up:

    blender -b --factory-startup --python scene.py --python tools/blender_check.py \
        --python-exit-code 1 -- scene.glb expected.json report.json

`expected.json` (written by the test) names the frames to look at, the objects with their
expected world matrices in Blender's axes, and the people with their expected vertices.
This script only measures; the test decides what passes. It writes `report.json`:

- `scene`: the frame rate, range, active camera, render size and the custom properties the
  importer made from the glTF scene's extras;
- `objects[name]`: per frame the translation error (m) and rotation error (degrees) of the
  object's world matrix;
- `people[name]`: per frame the largest distance (m) from a vertex of the evaluated (skinned or
  shape-keyed) mesh to hoipage's vertex, the vertex count, and the fraction of smooth faces;
  for rigs the rest pose's head and foot heights (Blender is z up);
- `meshes[name]`: face count, smooth-face count, whether custom normals are present;
- `obj[name]` when `expected.json` names an `obj_frame`: that OBJ file imported with Blender's
  default axes, and per group the largest distance from an expected point to the nearest
  imported vertex.
"""

import json
import math
import sys

import bpy


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :]
    expected_path = next(a for a in argv if a.endswith("expected.json"))
    report_path = next(a for a in argv if a.endswith("report.json"))
    with open(expected_path) as f:
        expected = json.load(f)
    scene = bpy.context.scene
    report = {
        "scene": {
            "fps": scene.render.fps / scene.render.fps_base,
            "fps_integer": scene.render.fps,
            "frame_start": scene.frame_start,
            "frame_end": scene.frame_end,
            "camera": scene.camera.name if scene.camera else None,
            "resolution": [scene.render.resolution_x, scene.render.resolution_y],
            "resolution_percentage": scene.render.resolution_percentage,
            "extras": {k: to_json(scene[k]) for k in scene.keys()},
        },
        "objects": {},
        "people": {},
        "meshes": {},
    }
    for obj in bpy.data.objects:
        if obj.type == "MESH":
            me = obj.data
            report["meshes"][obj.name] = {
                "faces": len(me.polygons),
                "smooth_faces": sum(p.use_smooth for p in me.polygons),
                "custom_normals": bool(me.has_custom_normals),
                "materials": [m.name for m in me.materials if m],
            }

    frames = expected["frames"]
    for name, mats in expected["objects"].items():
        obj = bpy.data.objects[name]
        rows = []
        for frame, want in zip(frames, mats):
            scene.frame_set(frame)
            # in double precision (mathutils keeps single): Blender's matrix against the list
            got = [[float(x) for x in row] for row in obj.matrix_world]
            dt = math.sqrt(sum((got[i][3] - want[i][3]) ** 2 for i in range(3)))
            # ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2): stable for small angles
            fro = math.sqrt(sum((got[i][j] - want[i][j]) ** 2 for i in range(3) for j in range(3)))
            angle = 2.0 * math.asin(min(1.0, fro / (2.0 * math.sqrt(2.0))))
            rows.append({"frame": frame, "translation_m": dt, "rotation_deg": math.degrees(angle)})
        report["objects"][name] = rows

    for name, per_frame in expected["people"].items():
        mesh_obj = bpy.data.objects[per_frame["mesh_object"]]
        entry = {"frames": [], "vertex_count": len(mesh_obj.data.vertices)}
        for frame, want in zip(frames, per_frame["vertices"]):
            scene.frame_set(frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            ev = mesh_obj.evaluated_get(depsgraph)
            me = ev.to_mesh()
            mw = ev.matrix_world
            worst = 0.0
            n = min(len(me.vertices), len(want) // 3)
            for i in range(n):
                p = mw @ me.vertices[i].co
                d = math.dist(p, want[3 * i : 3 * i + 3])
                worst = max(worst, d)
            ev.to_mesh_clear()
            entry["frames"].append({"frame": frame, "worst_vertex_m": worst, "compared": n})
        rig = bpy.data.objects.get(name)
        if rig is not None and rig.type == "ARMATURE":
            rig.data.pose_position = "REST"
            bpy.context.view_layer.update()
            mw = rig.matrix_world
            entry["rest_head_z"] = (mw @ rig.pose.bones[per_frame["head_bone"]].head).z
            entry["rest_foot_z"] = (mw @ rig.pose.bones[per_frame["foot_bone"]].head).z
            entry["bones"] = [b.name for b in rig.data.bones]
            rig.data.pose_position = "POSE"
            bpy.context.view_layer.update()
        report["people"][name] = entry

    if "obj_frame" in expected:
        report["obj"] = measure_obj(expected)

    with open(report_path, "w") as f:
        json.dump(report, f, indent=1)


def measure_obj(expected):
    """Imports one OBJ frame with Blender's default axes; per group, the largest distance from
    an expected point (Blender's world) to the nearest imported vertex, and the vertex count."""
    from mathutils import kdtree

    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=expected["obj_frame"])
    new = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    out = {}
    for name, flat in expected["obj_points"].items():
        # the importer names objects after the `o` lines; existing names get a .001 suffix
        match = [o for o in new if o.name == name or o.name.startswith(name + ".")]
        if not match:
            out[name] = {"found": False, "imported": [o.name for o in new]}
            continue
        obj = match[0]
        verts = [obj.matrix_world @ v.co for v in obj.data.vertices]
        tree = kdtree.KDTree(len(verts))
        for i, v in enumerate(verts):
            tree.insert(v, i)
        tree.balance()
        worst = 0.0
        for i in range(0, len(flat), 3):
            _, _, d = tree.find(flat[i : i + 3])
            worst = max(worst, d)
        out[name] = {
            "found": True,
            "vertices": len(verts),
            "worst_point_m": worst,
            "smooth_faces": sum(p.use_smooth for p in obj.data.polygons),
            "faces": len(obj.data.polygons),
        }
    return out


def to_json(v):
    if hasattr(v, "to_list"):
        return v.to_list()
    if hasattr(v, "to_dict"):
        return v.to_dict()
    return v


main()
