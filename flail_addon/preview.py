"""Preview renders: an automatic camera, Workbench (or EEVEE) settings, stills and movies."""

from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..solvers.camera import frame_points

ROLE_COLOURS = {
    "body": (0.75, 0.72, 0.68, 1.0),
    "handle": (0.35, 0.2, 0.08, 1.0),
    "link": (0.55, 0.55, 0.6, 1.0),
    "head": (0.3, 0.3, 0.33, 1.0),
    "target_body": (0.8, 0.15, 0.1, 1.0),
}


def eevee_engine_name() -> str:
    """EEVEE's identifier: BLENDER_EEVEE_NEXT in 4.2–4.5, BLENDER_EEVEE again in 5.0."""
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"


def colour_by_role(objects) -> None:
    for obj in objects:
        colour = ROLE_COLOURS.get(obj.get("flail_role", ""))
        if colour:
            obj.color = colour


def world_points(objects, frames) -> np.ndarray:
    """Bounding-box corners of the visible objects at each frame (what the camera must frame)."""
    scene = bpy.context.scene
    points = []
    for frame in frames:
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for obj in objects:
            if obj.type == "MESH" and obj.visible_get():
                evaluated = obj.evaluated_get(depsgraph)
                points.extend(tuple(evaluated.matrix_world @ Vector(c)) for c in evaluated.bound_box)
            elif obj.type == "EMPTY":
                points.append(tuple(obj.matrix_world.translation))
    return np.array(points)


def setup_camera_and_light(scene, points: np.ndarray, view_direction=(0.8, 0.5, -0.3)) -> bpy.types.Object:
    """Add (or reuse) a preview camera that frames ``points``, and a sun lamp."""
    width, height = scene.render.resolution_x, scene.render.resolution_y
    cam_data = bpy.data.cameras.get("FlailPreviewCamera") or bpy.data.cameras.new("FlailPreviewCamera")
    camera = bpy.data.objects.get("FlailPreviewCamera") or bpy.data.objects.new("FlailPreviewCamera", cam_data)
    if camera.name not in scene.collection.objects:
        scene.collection.objects.link(camera)
    cam_data.sensor_fit = "HORIZONTAL"
    fov = math.radians(50.0)
    cam_data.angle = fov
    # Blender's camera looks along its −Z, hence the view direction goes in as the camera's −Z column.
    position, rotation = frame_points(points, np.array(view_direction), fov, width / height)
    camera.matrix_world = Matrix.Translation(position.tolist()) @ Matrix(rotation.tolist()).to_4x4()
    cam_data.clip_end = 1000.0
    scene.camera = camera
    if bpy.data.objects.get("FlailPreviewSun") is None:
        sun = bpy.data.objects.new("FlailPreviewSun", bpy.data.lights.new("FlailPreviewSun", "SUN"))
        sun.rotation_euler = (math.radians(40), 0.0, math.radians(30))
        scene.collection.objects.link(sun)
    return camera


def setup_render(scene, engine: str = "WORKBENCH", resolution=(960, 540)) -> None:
    scene.render.engine = eevee_engine_name() if engine == "EEVEE" else "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    if scene.render.engine == "BLENDER_WORKBENCH":
        shading = scene.display.shading
        shading.light = "STUDIO"
        shading.color_type = "OBJECT"
        shading.show_shadows = True
        shading.show_cavity = False
    world = scene.world or bpy.data.worlds.new("FlailPreviewWorld")
    scene.world = world
    world.color = (0.05, 0.06, 0.08)


def add_ground(scene, size: float = 8.0) -> bpy.types.Object:
    obj = bpy.data.objects.get("FlailPreviewGround")
    if obj is None:
        mesh = bpy.data.meshes.new("FlailPreviewGround")
        h = size / 2
        mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
        obj = bpy.data.objects.new("FlailPreviewGround", mesh)
        obj.color = (0.28, 0.3, 0.27, 1.0)
        scene.collection.objects.link(obj)
    return obj


def render_still(scene, filepath: str) -> None:
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = filepath
    bpy.ops.render.render(write_still=True)
