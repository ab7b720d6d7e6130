"""Render a perspective preview of an islandkit .glb with Blender (Cycles on the CPU, no display).

    blender -b --factory-startup --python samples/render_preview.py -- island.glb preview.png [--close]

Made for the default 1500 m canvas; the camera looks at the canvas centre from the south, or with
``--close`` from low in the south-west at the western half (the erosion pair: the valleys show in
the low light).
"""
import math
import sys

import bpy
import numpy as np

if not hasattr(np, "bool"):  # Blender 3.4's glTF importer still uses np.bool, gone from numpy 1.24
    np.bool = bool

args = sys.argv[sys.argv.index("--") + 1 :]
src, out = args[:2]
close = "--close" in args[2:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
scene = bpy.context.scene

camera = bpy.data.cameras.new("camera")
camera.lens, camera.clip_end = 30, 20000
camera_object = bpy.data.objects.new("camera", camera)
if close:
    camera_object.location = (-620, -760, 360)
    camera_object.rotation_euler = (math.radians(70), 0, math.radians(-40))
else:
    camera_object.location = (0, -1500, 1100)
    camera_object.rotation_euler = (math.radians(55), 0, 0)
scene.collection.objects.link(camera_object)
scene.camera = camera_object

sun = bpy.data.lights.new("sun", "SUN")
sun.energy = 4
sun_object = bpy.data.objects.new("sun", sun)
sun_object.rotation_euler = (math.radians(40), math.radians(20), math.radians(30))
scene.collection.objects.link(sun_object)

scene.world = bpy.data.worlds.new("sky")
scene.world.use_nodes = True
background = scene.world.node_tree.nodes["Background"]
background.inputs[0].default_value = (0.6, 0.7, 0.8, 1)
background.inputs[1].default_value = 0.5

scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 16
scene.cycles.use_denoising = False  # Debian's build has no OpenImageDenoise
scene.render.resolution_x, scene.render.resolution_y = 800, 500
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
