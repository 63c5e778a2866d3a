"""Run by Blender (``blender -b --python blender_gltf.py -- <in.glb> <report.json> [<still.png> <frame>...]``),
not by vsynth's Python: import a glTF 2.0 file with Blender's own importer and report what came in
(each mesh's vertices, faces and shape keys, the keyframes of their animation, the scene's frame
range) as JSON; with a PNG, also render the frames named (Cycles on the CPU, a front camera on
the mesh) side by side into it. Debian's Blender 3.4 still calls ``numpy.bool``, which Debian's
numpy 1.24 no longer has: it is set back before the import (../shared/notes/services.md)."""

import json
import sys

import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool

import bpy  # noqa: E402


def report() -> dict:
    out = {"blender": bpy.app.version_string, "meshes": [],
           "frame_range": [bpy.context.scene.frame_start, bpy.context.scene.frame_end]}
    for ob in bpy.data.objects:
        if ob.type != "MESH":
            continue
        keys = ob.data.shape_keys
        mesh = {"name": ob.name, "vertices": len(ob.data.vertices), "faces": len(ob.data.polygons),
                "shape_keys": [k.name for k in keys.key_blocks][1:] if keys else [], "keyframes": 0, "fcurves": 0}
        if keys and keys.animation_data and keys.animation_data.action:
            curves = keys.animation_data.action.fcurves
            mesh["fcurves"] = len(curves)
            mesh["keyframes"] = max((len(c.keyframe_points) for c in curves), default=0)
            frames = [k.co[0] for c in curves for k in c.keyframe_points]
            mesh["keyframe_range"] = [min(frames), max(frames)] if frames else None
            mesh["animated_keys"] = sorted({c.data_path.split('"')[1] for c in curves if '"' in c.data_path})
        out["meshes"].append(mesh)
    return out


def render(png: str, frames: list[int]) -> None:
    """The frames rendered side by side: the mesh lit from the front, seen by an orthographic camera."""
    scene = bpy.context.scene
    mesh = next(ob for ob in bpy.data.objects if ob.type == "MESH")
    # glTF's +y up and +z toward the viewer are Blender's +z and -y: the camera looks along +y
    world = [mesh.matrix_world @ v.co for v in mesh.data.vertices]
    xs, zs = [v.x for v in world], [v.z for v in world]
    cam_data = bpy.data.cameras.new("front")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = 1.25 * max(max(xs) - min(xs), (max(zs) - min(zs)) * 4 / 3)
    cam = bpy.data.objects.new("front", cam_data)
    cam.location = ((max(xs) + min(xs)) / 2, -1.0, (max(zs) + min(zs)) / 2)
    cam.rotation_euler = (1.5707963, 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    light = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    light.data.energy = 3.0
    light.rotation_euler = (1.3, 0.0, 0.3)
    scene.collection.objects.link(light)
    sky = bpy.data.worlds.new("world")
    sky.color = (0.05, 0.03, 0.03)  # the mouth's inside
    scene.world = sky
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 32
    scene.render.dither_intensity = 0.0  # flat colours compress
    scene.cycles.use_denoising = False  # Debian builds it without OpenImageDenoise
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    scene.render.film_transparent = False
    import os
    import tempfile

    tiles = []
    tmp = tempfile.mkdtemp()
    for f in frames:
        scene.frame_set(f)
        scene.render.filepath = os.path.join(tmp, f"{f}.png")
        bpy.ops.render.render(write_still=True)
        tiles.append(scene.render.filepath)
    images = [bpy.data.images.load(t) for t in tiles]
    w, h = images[0].size
    big = bpy.data.images.new("still", w * len(images), h)
    pixels = [0.0] * (w * len(images) * h * 4)
    for k, im in enumerate(images):
        px = list(im.pixels)
        for row in range(h):
            a = (row * w * len(images) + k * w) * 4
            pixels[a:a + w * 4] = px[row * w * 4:(row + 1) * w * 4]
    big.pixels = pixels
    big.filepath_raw = png
    big.file_format = "PNG"
    big.save()


def main() -> None:
    args = sys.argv[sys.argv.index("--") + 1:]
    gltf, out = args[0], args[1]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=gltf)
    with open(out, "w") as f:
        json.dump(report(), f, indent=1)
    if len(args) > 2:
        render(args[2], [int(x) for x in args[3:]] or [bpy.context.scene.frame_start])


main()
