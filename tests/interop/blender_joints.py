"""Imports a BVH file with Blender's own importer and prints every joint's world position.

Run by blender_import_test.cc as
  blender -b --factory-startup --python-exit-code 3 --python blender_joints.py -- IN.bvh OUT.json F0,F1,...
It writes {"frames": {"F": {"joint": [x, y, z], ...}, ...}} with positions in metres in Blender's
world frame (Z up: Blender's importer maps BVH (x, y, z) to (x, -z, y)), each joint's position
being its pose bone's head, evaluated at BVH frame F (scene frame 1 + F: the importer keys the
file's first frame at frame_start = 1).
"""
import builtins
import json
import sys

import bpy
from bpy_extras.io_utils import axis_conversion
import io_anim_bvh.import_bvh as import_bvh


def _open_without_universal_newlines(file, mode="r", *args, **kwargs):
    # Blender 3.4's importer opens the file with mode 'rU'; Python 3.11 removed the 'U' flag
    # (text mode reads every newline convention anyway). The workaround belongs to the test.
    return builtins.open(file, mode.replace("U", ""), *args, **kwargs)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:]
    if len(argv) != 3:
        raise SystemExit("usage: blender_joints.py -- IN.bvh OUT.json F0,F1,...")
    bvh_path, out_path = argv[0], argv[1]
    frames = [int(f) for f in argv[2].split(",")]
    import_bvh.open = _open_without_universal_newlines
    # posecast writes centimetres; the importer's default axes (forward -Z, up Y) are BVH's.
    result = import_bvh.load(
        bpy.context, bvh_path, global_scale=0.01, frame_start=1, use_fps_scale=False,
        global_matrix=axis_conversion(from_forward="-Z", from_up="Y").to_4x4(),
        rotate_mode="NATIVE")
    if result != {"FINISHED"}:
        raise SystemExit("import_bvh.load returned %r" % (result,))
    armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    if len(armatures) != 1:
        raise SystemExit("expected one armature, found %d" % len(armatures))
    arm = armatures[0]
    out = {"frames": {}}
    scene = bpy.context.scene
    for f in frames:
        scene.frame_set(1 + f)
        joints = {}
        for bone in arm.pose.bones:
            p = arm.matrix_world @ bone.head
            joints[bone.name] = [p.x, p.y, p.z]
        out["frames"][str(f)] = joints
    with open(out_path, "w") as stream:
        json.dump(out, stream)
    print("blender_joints: %d joints at %d frames" % (len(arm.pose.bones), len(frames)))


main()
