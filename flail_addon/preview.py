"""Preview renders: an automatic camera, Workbench (or EEVEE) settings, stills and movies, and reading
rendered images back as arrays (for onion-skin stills; the compositing itself is in solvers/onion.py)."""

from __future__ import annotations

import contextlib
import math

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..solvers.scene.camera import frame_points
from ..solvers.scene.meshes import ground_square
from ..solvers.scene.onion import image_from_pixels, pixels_from_image
from .ownership import ROLE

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
    """Workbench's Object colour: body, handle, chain, head and target each in its own. EEVEE reads
    materials instead: objects without one get a plain material of their role's colour."""
    for obj in objects:
        colour = ROLE_COLOURS.get(obj.get(ROLE, ""))
        if colour:
            obj.color = colour
            if obj.type == "MESH" and not obj.data.materials:
                obj.data.materials.append(_role_material(obj[ROLE], colour))


def _role_material(role: str, colour) -> bpy.types.Material:
    """A plain material of ``colour`` (node-based in 5.0, where every material has nodes)."""
    name = f"FlailPreview_{role}"
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.diffuse_color = colour
    material.roughness = 0.6
    bsdf = material.node_tree.nodes.get("Principled BSDF") if material.node_tree else None
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = colour
    return material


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
    """Workbench (flat studio light, object colours) or EEVEE at few samples: a preview, not a beauty
    render. The Standard view transform keeps the colours as set (AgX and Filmic wash them out)."""
    scene.render.engine = eevee_engine_name() if engine == "EEVEE" else "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    with contextlib.suppress(TypeError):
        scene.view_settings.view_transform = "Standard"
        scene.view_settings.look = "None"
    if scene.render.engine != "BLENDER_WORKBENCH" and hasattr(scene, "eevee"):
        scene.eevee.taa_render_samples = 8
    if scene.render.engine == "BLENDER_WORKBENCH":
        shading = scene.display.shading
        shading.light = "STUDIO"
        shading.color_type = "OBJECT"
        shading.show_shadows = True
        shading.show_cavity = False
        scene.display.render_aa = "5"  # 5 samples: clean thin chain links at 2/3 of the default's cost
    world = scene.world or bpy.data.worlds.new("FlailPreviewWorld")
    scene.world = world
    world.color = (0.05, 0.06, 0.08)


def add_ground(scene, size: float = 8.0, centre=(0.0, 0.0)) -> bpy.types.Object:
    """A square of ground (the one there is, resized), ``size`` m wide around ``centre`` (x, y)."""
    obj = bpy.data.objects.get("FlailPreviewGround")
    if obj is None:
        obj = bpy.data.objects.new("FlailPreviewGround", bpy.data.meshes.new("FlailPreviewGround"))
        obj.color = (0.28, 0.3, 0.27, 1.0)
        obj.data.materials.append(_role_material("ground", obj.color))
        scene.collection.objects.link(obj)
    mesh = obj.data
    mesh.clear_geometry()
    square = ground_square(size)
    mesh.from_pydata(square.vertices.tolist(), [], square.faces)
    mesh.update()
    obj.location = (centre[0], centre[1], 0.0)
    return obj


def render_still(scene, filepath: str, rgba: bool = False) -> None:
    """Render the current frame to a PNG (RGBA keeps a transparent film's alpha)."""
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "IMAGE"
    settings.file_format = "PNG"
    settings.color_mode = "RGBA" if rgba else "RGB"
    scene.render.filepath = filepath
    bpy.ops.render.render(write_still=True)


def set_video_output(scene) -> None:
    """H.264 in an MP4 through FFmpeg. Blender 5.0 first wants the output to be a video at all
    (``media_type``); 4.2 has no such switch."""
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "VIDEO"
    settings.file_format = "FFMPEG"
    ffmpeg = scene.render.ffmpeg
    ffmpeg.format = "MPEG4"
    ffmpeg.codec = "H264"
    ffmpeg.constant_rate_factor = "HIGH"
    ffmpeg.ffmpeg_preset = "GOOD"
    ffmpeg.audio_codec = "NONE"


def render_movie(scene, filepath: str, frame_start: int, frame_end: int) -> None:
    """Render ``frame_start``..``frame_end`` into one MP4 at ``filepath`` (the scene's range is restored)."""
    previous = scene.frame_start, scene.frame_end, scene.frame_current
    set_video_output(scene)
    scene.frame_start, scene.frame_end = frame_start, frame_end
    scene.render.filepath = filepath
    scene.render.use_file_extension = False
    try:
        bpy.ops.render.render(animation=True)
    finally:
        scene.frame_start, scene.frame_end = previous[:2]
        scene.frame_set(previous[2])


@contextlib.contextmanager
def hidden_in_render(objects):
    """Leave ``objects`` out of renders for the block."""
    saved = [(obj, obj.hide_render) for obj in objects]
    try:
        for obj in objects:
            obj.hide_render = True
        yield
    finally:
        for obj, hide in saved:
            obj.hide_render = hide


def read_image(filepath: str) -> np.ndarray:
    """An image file as a top-down (H, W, 4) float array (8-bit files: the stored values / 255)."""
    image = bpy.data.images.load(filepath, check_existing=False)
    try:
        width, height = image.size
        flat = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(flat)
        return image_from_pixels(flat, width, height)
    finally:
        bpy.data.images.remove(image)


def write_png(filepath: str, rgb: np.ndarray) -> None:
    """Save a top-down (H, W, 3) float array as an 8-bit RGB PNG."""
    height, width = rgb.shape[:2]
    rgba = np.concatenate([rgb[..., :3], np.ones((height, width, 1))], axis=-1)
    image = bpy.data.images.new("FlailPreviewStill", width, height, alpha=False)
    try:
        image.pixels.foreach_set(pixels_from_image(rgba))
        image.filepath_raw = filepath
        image.file_format = "PNG"
        image.save()
    finally:
        bpy.data.images.remove(image)
