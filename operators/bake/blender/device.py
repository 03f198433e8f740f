"""The Cycles device of a bake: the CPU, or a GPU through CUDA, OptiX, HIP or oneAPI.

``BakeOptions.device`` (the CLI's ``--device``, the panel, ``blender -b`` and every farm
worker read the same field) is one of ``Device``. ``auto`` takes the first GPU backend
in ``AUTO_ORDER`` that has a device (OptiX before CUDA on NVIDIA: the same cards, faster
ray tracing), else the CPU; naming a backend that has no device here is an error naming
what this Blender sees, never a silent CPU bake. The PyPI bpy wheel ships CUDA, OptiX,
HIP and oneAPI kernels; a card newer than its cubins (an H100, sm_90) JIT-compiles the
PTX on its first render, which the first point pays for.
"""

from __future__ import annotations

import bpy

from mrgrid.errors import InputError
from operators.bake.options import Device

#: GPU backends ``auto`` tries, best first.
AUTO_ORDER = ("OPTIX", "CUDA", "HIP", "ONEAPI", "METAL")


def _cycles_prefs():
    addon = bpy.context.preferences.addons.get("cycles")
    return None if addon is None else addon.preferences


def gpu_devices(backend: str) -> list[str]:
    """Names of the devices Cycles lists for ``backend`` (``OPTIX``, ``CUDA`` …); [] when none or unknown."""
    prefs = _cycles_prefs()
    if prefs is None:
        return []
    try:
        prefs.compute_device_type = backend
    except TypeError:  # this Blender build has no such backend
        return []
    prefs.refresh_devices()
    return [d.name for d in prefs.devices if d.type == backend]


def available() -> dict[str, list[str]]:
    """Every GPU backend with at least one device: ``{"OPTIX": ["NVIDIA H100 …"], …}``."""
    found = {b: gpu_devices(b) for b in AUTO_ORDER}
    return {b: names for b, names in found.items() if names}


def configure_device(scene: bpy.types.Scene, device: Device | str) -> str:
    """Set ``scene`` to render on ``device``; returns what it renders on (``"CPU"``, ``"OPTIX: <name>"``)."""
    want = Device(device)
    if want is Device.CPU:
        scene.cycles.device = "CPU"
        return "CPU"
    backends = AUTO_ORDER if want is Device.AUTO else (want.value.upper(),)
    for backend in backends:
        names = gpu_devices(backend)
        if names:
            prefs = _cycles_prefs()
            prefs.compute_device_type = backend
            for d in prefs.devices:
                d.use = d.type == backend
            scene.cycles.device = "GPU"
            return f"{backend}: {', '.join(names)}"
    if want is Device.AUTO:
        scene.cycles.device = "CPU"
        return "CPU"
    seen = available()
    listing = "; ".join(f"{b}: {', '.join(n)}" for b, n in seen.items()) or "no GPU at all"
    raise InputError(None, f"no {want.value.upper()} device in this Blender ({listing}); use --device auto or cpu",
                     "bake option device")


def describe(scene: bpy.types.Scene) -> str:
    """What ``scene`` renders on now (``"CPU"``, ``"OPTIX: <name>"``), for the bake report."""
    prefs = _cycles_prefs()
    if scene.cycles.device != "GPU" or prefs is None:
        return "CPU"
    return f"{prefs.compute_device_type}: {', '.join(d.name for d in prefs.devices if d.use) or 'none'}"
