"""The clicks' refinement to the targets' centres (operators/reconstruct/gcp_refine.py) on rendered equirect captures.

A camera 50 m above flat grass sees 2.5 m black-and-white checkers (the demo site's targets) at
several distances and bearings, rendered with 4 × 4 rays a pixel (the pixel's footprint), noise and
8-bit codes; each click is off by up to a pixel and must come back to the true projection.
Pure numpy (milliseconds to a second). The demo site's end-to-end figure is in test_reconstruct_demo.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrgrid.conventions import equirect_px_from_dirs
from mrgrid.conventions.colour import encode_srgb8
from operators.reconstruct.gcp import GcpObservation
from operators.reconstruct.gcp_refine import refine_click, refine_clicks

W, H = 512, 256
CAMERA = np.array([0.0, 0.0, 50.0])
TARGET_M = 2.5
#: Target centres on the ground (z = 0): near, far, near the nadir, across the seam (−X).
TARGETS = np.array([[30.0, 10.0, 0.0], [-60.0, 45.0, 0.0], [3.0, -2.0, 0.0], [-70.0, 0.5, 0.0], [20.0, -60.0, 0.0]])


def _render(targets: np.ndarray, rot_deg: float = 20.0, seed: int = 0, texture: float = 0.015) -> np.ndarray:
    """(H, W, 3) uint8 capture from CAMERA (world_from_pano = identity): grass with a smooth texture,
    the checkers rotated by ``rot_deg`` about the vertical, 4 × 4 rays a pixel, noise."""
    rng = np.random.default_rng(seed)
    ss = 4
    off = (np.arange(ss) + 0.5) / ss
    cols = (np.arange(W)[:, None] + off[None]).ravel()
    rows = (np.arange(H)[:, None] + off[None]).ravel()
    y, x = np.meshgrid(rows, cols, indexing="ij")
    phi = np.pi - 2 * np.pi * x / W
    theta = np.pi * y / H
    d = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    down = d[..., 2] < -1e-3
    t = np.where(down, -CAMERA[2] / np.where(down, d[..., 2], -1), 0)
    p = CAMERA + t[..., None] * d
    grass = 0.06 + texture * np.sin(p[..., 0] * 0.7) * np.cos(p[..., 1] * 0.9)
    lum = np.where(down, grass, 0.5)
    c, s = math.cos(math.radians(rot_deg)), math.sin(math.radians(rot_deg))
    for q in targets:
        lx = c * (p[..., 0] - q[0]) + s * (p[..., 1] - q[1])
        ly = -s * (p[..., 0] - q[0]) + c * (p[..., 1] - q[1])
        inside = down & (np.abs(lx) < TARGET_M / 2) & (np.abs(ly) < TARGET_M / 2)
        white = (lx > 0) == (ly > 0)
        lum = np.where(inside, np.where(white, 0.56, 0.01), lum)
    lum = lum.reshape(H, ss, W, ss).mean((1, 3))
    lum = lum * (1 + rng.normal(0, 0.03, lum.shape))
    return encode_srgb8(np.repeat(lum[..., None], 3, -1))


def _true_px(q: np.ndarray) -> np.ndarray:
    return equirect_px_from_dirs(q - CAMERA, W, H)


def _angular_px(a, b) -> float:
    """Distance of two equirect positions in capture pixels of angle (x shrinks by sin θ)."""
    dx = (a[0] - b[0] + W / 2) % W - W / 2
    return math.hypot(dx * math.sin(math.pi * b[1] / H), a[1] - b[1])


def _half(q: np.ndarray) -> float:
    return math.atan2(TARGET_M / 2, float(np.linalg.norm(q - CAMERA)))


def test_clicks_a_pixel_off_come_back_to_the_targets_centres():
    from operators.reconstruct.gcp_refine import luminance

    lum = luminance(_render(TARGETS))
    rng = np.random.default_rng(1)
    before, after = [], []
    for q in TARGETS:
        truth = _true_px(q)
        for _ in range(4):
            # a click off by 0.5–1 px of angle in a random direction (x scaled up where the equirect stretches)
            a, r = rng.uniform(0, 2 * np.pi), rng.uniform(0.5, 1.0)
            click = (float((truth[0] + r * math.cos(a) / math.sin(math.pi * truth[1] / H)) % W),
                     float(truth[1] + r * math.sin(a)))
            centre, shift, why = refine_click(lum, None, click, _half(q), 1.5)
            assert why == "", (q, why)
            before.append(_angular_px(click, truth))
            after.append(_angular_px(centre, truth))
            assert shift == pytest.approx(_angular_px(click, centre), rel=0.05, abs=0.02)
    assert min(before) >= 0.49
    assert max(after) < 0.2 and float(np.sqrt(np.mean(np.square(after)))) < 0.1, np.round(after, 3)


def test_no_target_a_vehicle_or_a_far_jump_keeps_the_click():
    from operators.reconstruct.gcp_refine import luminance

    q = TARGETS[0]
    truth = _true_px(q)
    click = (float(truth[0]) + 0.3, float(truth[1]) - 0.2)
    # no target in the capture (hidden, or never laid): plain grass. A ground texture with a bump of the
    # target's size can pass for one; max_shift_px bounds what that costs.
    blank = luminance(_render(TARGETS[:0], texture=0.0))
    assert refine_click(blank, None, click, _half(q), 1.5) == (click, 0.0, "no contrast against the background")
    lum = luminance(_render(TARGETS))
    mask = np.zeros((H, W), bool)
    mask[int(truth[1]) - 1:int(truth[1]) + 2, int(truth[0]) - 6:int(truth[0]) - 3] = True
    centre, shift, why = refine_click(lum, mask, click, _half(q), 1.5)
    assert (centre, shift) == (click, 0.0) and why == "the vehicle mask reaches the target"
    far = (float(truth[0]) + 2.5, float(truth[1]))  # 2.5 px off: the centre found is beyond max_shift_px
    centre, shift, why = refine_click(lum, None, far, _half(q), 1.0)
    assert centre == far and "more than 1.00 px from the click" in why


def test_refine_clicks_reads_each_capture_and_reports_every_click(tmp_path):
    from PIL import Image

    (tmp_path / "c").mkdir()
    Image.fromarray(_render(TARGETS[:2])).save(tmp_path / "c" / "a.png")
    Image.fromarray(_render(TARGETS[:2], rot_deg=-35.0, seed=2)).save(tmp_path / "c" / "b.png")
    obs, ranges = [], {}
    for image in ("c/b.png", "c/a.png"):
        for j, q in enumerate(TARGETS[:2]):
            x, y = _true_px(q) + [0.4, -0.3]
            obs.append(GcpObservation(image, f"GCP{j + 1}", float(x), float(y), len(obs) + 2))
            ranges[image, f"GCP{j + 1}"] = float(np.linalg.norm(q - CAMERA))
    del ranges["c/a.png", "GCP2"]  # as if its panorama had not registered
    rep = refine_clicks(tmp_path, obs, ranges, TARGET_M, None, 1.5)
    d = rep.to_dict()
    assert d["refined"] == 3 and d["kept"] == [{"image": "a.png", "gcp": "GCP2",
                                                "why": "no distance to the target (its panorama did not register)"}]
    assert len(d["clicks"]) == 4 and 0.3 < d["shift_px_median"] < 0.8
    for c in rep.clicks:
        if not c.why_kept:
            q = TARGETS[int(c.gcp[-1]) - 1]
            # a target 1 px in half-width is seen by a few pixels: their phase leaves up to ~0.3 px
            assert _angular_px(c.refined, _true_px(q)) < min(0.3, 0.6 * _angular_px(c.clicked, _true_px(q)))
            assert c.half_width_px == pytest.approx(_half(q) / (2 * np.pi / W))
