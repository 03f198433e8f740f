"""The render settings a bake owns (engine, device, sampling, denoiser, passes, film, output): the rest of the scene is the artist's."""

from __future__ import annotations

import bpy

from mrgrid.errors import InputError
from operators.bake.blender.device import configure_device
from operators.bake.options import BakeOptions


def configure_render(scene: bpy.types.Scene, options: BakeOptions, face_size: int) -> None:
    """The render settings the bake owns: engine, sampling, passes, film, output."""
    r, c = scene.render, scene.cycles
    r.engine = "CYCLES"
    configure_device(scene, options.device)
    c.samples = options.samples
    c.use_adaptive_sampling = options.adaptive
    c.adaptive_threshold = options.adaptive_threshold
    c.adaptive_min_samples = options.adaptive_min_samples
    c.use_denoising = options.denoise
    if options.denoise:
        try:
            c.denoiser = "OPENIMAGEDENOISE"
        except TypeError:  # a build without it (Debian's Blender 3.4): the enum has no such item
            raise InputError(None, f"{blender_version()} has no OpenImageDenoise; bake with --no-denoise "
                             "(and more samples) or use an official Blender build", "denoise") from None
        c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
        c.denoising_prefilter = str(options.denoise_prefilter).upper()
        if hasattr(c, "denoising_quality"):  # Blender ≥ 4.1
            c.denoising_quality = str(options.denoise_quality).upper()
    c.seed = options.seed
    c.use_animated_seed = False
    r.threads_mode = "FIXED" if options.threads else "AUTO"
    if options.threads:
        r.threads = options.threads
    r.film_transparent = True
    r.use_persistent_data = True
    r.resolution_x = r.resolution_y = face_size
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.use_border = False
    for vl in scene.view_layers:
        vl.use_pass_z = True
        vl.cycles.use_pass_shadow_catcher = True
    im = r.image_settings
    if hasattr(im, "media_type"):  # Blender 5: set before the file format
        im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"


def blender_version() -> str:
    return f"Blender {bpy.app.version_string}" + (" (bpy module)" if bpy.app.binary_path == "" else "")
