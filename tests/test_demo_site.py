"""Demo site, pure parts (no bpy): options, flight + GPS, sun alignment, palace, terrain, survey, CLI errors."""

from __future__ import annotations

import dataclasses
from datetime import UTC, date, datetime

import numpy as np
import pytest

from mrgrid.cli import main
from mrgrid.conventions import equirect_dirs, equirect_px_from_dirs
from mrgrid.errors import InputError
from operators.demo_site import (
    PRESETS,
    Size,
    flight,
    geometry,
    ground,
    palace,
    preset,
    site_meshes,
    sun,
    survey,
    terrain,
)
from operators.demo_site.options import DemoSiteOptions

T0 = datetime(2025, 5, 1, 1, 0, 0, tzinfo=UTC)


# ------------------------------------------------------------------ options
def test_presets_are_valid_and_sized_as_the_issue_says():
    for o in PRESETS.values():
        o.check()
    tiny, small, paper = PRESETS[Size.TINY], PRESETS[Size.SMALL], PRESETS[Size.PAPER]
    assert tiny.n_captures <= 10 and tiny.grid_counts == 3
    assert 20 <= small.n_captures <= 28 and small.grid_counts == 5
    assert (paper.n_captures, paper.width, paper.height) == (174, 2048, 1024)
    assert (paper.area_m, paper.grid_spacing_m, paper.grid_counts) == (400.0, 20.0, 21)


@pytest.mark.parametrize("change, field", [
    ({"n_captures": 2}, "n_captures"),
    ({"width": 1000, "height": 400}, "width"),
    ({"width": 513, "height": 256}, "width"),
    ({"hdri": "moon"}, "hdri"),
    ({"date": "2025-02-30"}, "date"),
    ({"survey_keep": 0.0}, "survey_keep"),
    ({"grid_spacing_m": 500.0}, "grid_spacing_m"),
])
def test_bad_options_name_their_field(change, field):
    with pytest.raises(InputError) as e:
        dataclasses.replace(PRESETS[Size.TINY], **change).check("out")
    assert e.value.field == field


def test_unknown_size_is_a_clear_error():
    with pytest.raises(InputError, match="unknown size 'huge'"):
        preset("huge")


def test_cli_bad_input_exits_with_one_line(tmp_path, capsys):
    assert main(["demo-site", "--out", str(tmp_path / "p"), "--n-captures", "2"]) == 1
    assert "at least 3 captures" in capsys.readouterr().err
    assert main(["demo-site", "--out", str(tmp_path / "p"), "--width", "1000", "--height", "400"]) == 1
    assert "2:1" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["demo-site", "--out", str(blocker / "sub")]) == 1
    assert "cannot write the output folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["demo-site", "--size", "huge", "--out", str(tmp_path / "p")])
    assert e.value.code == 2
    assert not (tmp_path / "p").exists()


# ------------------------------------------------------------------ flight
def test_enu_wgs84_round_trip_and_scale():
    lat0, lon0, h0 = 34.69, 135.80, 100.0
    enu = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 100.0, 50.0]])
    llh = flight.wgs84_from_enu(enu, lat0, lon0, h0)
    assert np.allclose(llh[0], [lat0, lon0, h0], atol=1e-9)
    assert llh[1, 1] > lon0 and llh[2, 0] > lat0  # east = +lon, north = +lat
    assert abs((llh[2, 0] - lat0) * 110_950 - 100) < 0.5  # ~111 km per degree of latitude
    assert np.allclose(flight.enu_from_wgs84(llh, lat0, lon0, h0), enu, atol=1e-6)


@pytest.mark.parametrize("size", [Size.TINY, Size.SMALL])
def test_flight_is_seeded_and_plausible(size):
    o = PRESETS[size]
    a, b = flight.make_flight(o, T0), flight.make_flight(o, T0)
    assert np.array_equal(a.centres, b.centres) and np.array_equal(a.gps_wgs84, b.gps_wgs84)
    c = flight.make_flight(dataclasses.replace(o, seed=1), T0)
    assert not np.allclose(a.centres, c.centres)
    assert a.centres.shape == (o.n_captures, 3)
    reach = o.area_m / 2 + o.flight_margin_m
    assert np.abs(a.centres[:, :2]).max() <= reach + 10
    assert np.abs(a.centres[:, 2] - o.altitude_m).max() <= o.altitude_variation_m + 1e-9
    for r in a.world_from_pano:
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and np.linalg.det(r) > 0
        assert np.degrees(np.arccos(r[2, 2])) < 5 * o.attitude_sigma_deg + 1  # nearly level
    dt = np.diff([t.timestamp() for t in a.times])
    assert np.all(dt > 0)
    mid = (a.times[0].timestamp() + a.times[-1].timestamp()) / 2
    assert abs(mid - T0.timestamp()) < 1.0


def test_gps_noise_has_the_requested_sigma():
    o = dataclasses.replace(PRESETS[Size.SMALL], n_captures=3000)
    f = flight.make_flight(o, T0)
    err = flight.enu_from_wgs84(f.gps_wgs84, o.lat_deg, o.lon_deg, o.height_m) - f.centres
    assert np.allclose(err.std(axis=0), [2.0, 2.0, 3.0], rtol=0.08)
    assert np.abs(err.mean(axis=0)).max() < 0.2


def test_vehicle_mask_is_near_the_zenith():
    m = flight.vehicle_mask(512, 256, 60.0)
    assert m[0].all() and not m[128:].any()  # zenith row hidden, lower hemisphere free
    assert 0.16 < m.mean() < 0.22
    lin = np.full((256, 512, 3), 0.5, np.float32)
    painted = flight.paint_vehicle(lin, m, 60.0)
    assert np.array_equal(painted[~m], lin[~m]) and not np.allclose(painted[m], 0.5)


# ------------------------------------------------------------------ sun
def test_sun_direction_of_a_synthetic_sky():
    w, h = 256, 128
    sky = np.full((h, w, 3), 0.2, np.float32)
    d = np.array([np.cos(0.4) * np.sin(1.0), np.cos(0.4) * np.cos(1.0), np.sin(0.4)])  # el 0.4, az 1.0
    x, y = equirect_px_from_dirs(d, w, h)
    sky[int(y), int(x)] = 5000.0
    el, az = sun.elevation_azimuth(sun.sun_direction(sky))
    texel = np.pi / h
    assert abs(el - 0.4) < texel and abs(az - 1.0) < 2 * texel


def test_time_for_elevation_matches_pvlib_and_rejects_the_unreachable():
    from mrgrid.solar import solar_position

    target = np.radians(30.0)
    for afternoon in (False, True):
        t = sun.time_for_elevation(target, date(2025, 5, 1), 34.69, 135.80, 100.0, afternoon)
        sp = solar_position(t, 34.69, 135.80, 100.0)
        assert abs(np.degrees(sp.elevation) - 30.0) < 0.01
        assert (sp.azimuth > np.pi) == afternoon
    with pytest.raises(InputError, match="never reaches"):
        sun.time_for_elevation(np.radians(85.0), date(2025, 12, 21), 34.69, 135.80)


def test_align_sky_rolls_the_hdri_onto_the_solar_azimuth():
    pytest.importorskip("pvlib")
    try:
        hdri = sun.read_rgb_exr(sun.hdri_path("sunrise"))
    except InputError:
        pytest.skip("bpy wheel (bundled HDRIs) not installed")
    sky, a = sun.align_sky(hdri, "sunrise", date(2025, 5, 1), 34.69, 135.80, 100.0)
    d = a.to_dict()
    col = 360.0 / hdri.shape[1]
    assert abs(d["elevation_error_deg"]) < 0.01 and abs(d["azimuth_error_deg"]) <= col / 2 + 0.05
    assert np.array_equal(sky, (np.roll(hdri, a.roll_px, axis=1) * np.float32(a.strength)).astype(np.float32))
    assert abs(sun.horizontal_irradiance(sky) - sun.TARGET_IRRADIANCE) < 1e-3


# ------------------------------------------------------------------ geometry
def _signed_volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


def test_closed_primitives_face_outwards():
    assert _signed_volume(*geometry.box((0, 0, 0), (2, 3, 4))) == pytest.approx(24.0)
    assert _signed_volume(*geometry.gable_prism((0, 0, 0), (4, 2), 1.0, True)) > 0
    assert _signed_volume(*geometry.gable_prism((0, 0, 0), (2, 4), 1.0, False)) > 0
    v, f = geometry.cylinders(np.zeros((1, 3)), 1.0, 2.0, sides=64)
    n = geometry.face_normals(v, f)
    c = v[f].mean(1)
    side = np.abs(n[:, 2]) < 0.5
    assert (np.einsum("ij,ij->i", n[side, :2], c[side, :2]) > 0).all()


def test_palace_full_size_is_several_hundred_thousand_triangles():
    parts = palace.buildings(1.0)
    total = sum(m.n_triangles for _, m, _, _ in parts)
    assert 250_000 <= total <= 900_000
    for name, m, _, _ in parts:
        assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices), name
        assert set(np.unique(m.part)) <= set(range(len(palace.PARTS)))
    assert sum(m.n_triangles for _, m, _, _ in palace.buildings(0.35)) < total / 2


def test_roof_is_an_irimoya_with_a_ridge_on_top():
    a, b, z0 = 20.0, 10.0, 8.0
    z = lambda x, y: palace.roof_height(x, y, a, b, z0, 0.8, a - 7.5, 0.0, 0.0, 0.4)  # noqa: E731
    assert z(0, 0) == pytest.approx(z0 + 8.0) and z(0, b) == pytest.approx(z0)
    assert z(a, 0) == pytest.approx(z0)  # the hip end falls to the eaves
    assert z(a - 7.5 + 0.01, 0) < z(a - 7.5 - 0.01, 0) - 1.0  # the gable: a vertical step


# ------------------------------------------------------------------ terrain
@pytest.fixture(scope="module")
def layout():
    o = PRESETS[Size.TINY]
    return terrain.make_layout(o.seed, o.terrain_size_m, o.texture_size_m, o.area_m / 2 + o.flight_margin_m,
                               o.altitude_m, o.n_trees)


def test_layout_is_seeded(layout):
    o = PRESETS[Size.TINY]
    again = terrain.make_layout(o.seed, o.terrain_size_m, o.texture_size_m, 60.0, 50.0, o.n_trees)
    assert np.array_equal(layout.trees, again.trees) and layout.buildings == again.buildings
    other = terrain.make_layout(7, o.terrain_size_m, o.texture_size_m, 60.0, 50.0, o.n_trees)
    assert not np.array_equal(layout.trees[:5], other.trees[:5])


def test_relief_is_flat_under_the_monuments_and_hills_at_the_edge(layout):
    x0, y0, x1, y1 = palace.COMPOUND
    xs, ys = np.meshgrid(np.linspace(x0, x1, 30), np.linspace(y0, y1, 30))
    assert np.abs(layout.height(xs, ys)).max() < 1e-9
    edge = layout.height(np.full(50, layout.terrain_size / 2), np.linspace(-300, 300, 50))
    assert edge.min() > 10.0
    v, f, uv = site_meshes.terrain_mesh(layout, 4.0)
    assert f.max() < len(v) and uv.shape == (len(v), 2)


def test_nothing_real_stands_on_the_palace_or_in_the_pond(layout):
    t = layout.trees
    assert len(t) == PRESETS[Size.TINY].n_trees
    for x0, y0, x1, y1 in layout.flat_zones:
        assert not ((t[:, 0] > x0) & (t[:, 0] < x1) & (t[:, 1] > y0) & (t[:, 1] < y1)).any()
    assert not layout.in_pond(t[:, 0], t[:, 1]).any()
    assert len(layout.buildings) >= 5


def test_distant_hills_close_the_horizon(layout):
    v, f, _ = site_meshes.mountain_mesh(layout, eye_z=50.0)
    r = np.hypot(v[:, 0], v[:, 1])
    far = r > 2000
    el = np.degrees(np.arctan2(v[far, 2] - 50.0, r[far]))
    assert el.min() > 1.0 and el.max() < 6.0


def test_ground_texture_has_detail_at_every_scale(layout):
    a = ground.ground_albedo(layout, 512, 0)
    assert a.shape == (512, 512, 3) and a.dtype == np.float32 and 0 <= a.min() and a.max() <= 1
    lum = a.mean(-1)
    fine = np.abs(np.diff(lum, axis=1)).mean()
    assert fine > 0.004  # texel-to-texel variation: features for SfM
    assert np.array_equal(a, ground.ground_albedo(layout, 512, 0))


# ------------------------------------------------------------------ survey
def test_point_triangle_distance_against_brute_force():
    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(3, 3))
    p = rng.normal(size=(300, 3)) * 2
    uv = rng.random((100_000, 2))
    flipped = uv.sum(1) > 1
    uv[flipped] = 1 - uv[flipped]
    pts = a + uv[:, :1] * (b - a) + uv[:, 1:] * (c - a)
    brute = np.array([np.linalg.norm(pts - q, axis=1).min() for q in p])
    exact = survey.point_triangle_distance(p, a[None], b[None], c[None])
    assert (exact <= brute + 1e-9).all() and np.abs(exact - brute).max() < 0.02


def test_survey_mesh_is_decimated_and_its_error_is_small(layout):
    v, f, _ = site_meshes.terrain_mesh(layout, 8.0)
    sv, sf = survey.make_survey(v, f, 0.3, 0.05, seed=0)
    assert 0.2 * len(f) < len(sf) < 0.4 * len(f)
    err = survey.mesh_error((sv, sf), (v, f), max_edge=16.0, n_samples=4000, seed=0, region=100.0)
    assert err["accuracy_survey_to_truth"]["rms_m"] < 0.3
    self_err = survey.mesh_error((v, f), (v, f), max_edge=16.0, n_samples=2000, seed=0)
    assert self_err["accuracy_survey_to_truth"]["max_m"] < 1e-6


def test_equirect_dirs_are_what_the_mask_uses():
    # the mask's "elevation" is the pano-frame elevation of the convention's pixel centres
    d = equirect_dirs(64, 32)
    m = flight.vehicle_mask(64, 32, 60.0)
    assert (np.degrees(np.arcsin(d[m][:, 2])) > flight.STRUT_LOW_DEG).all()


def test_options_defaults_are_the_tiny_preset():
    assert DemoSiteOptions() == PRESETS[Size.TINY]


def test_paper_configuration_plans_without_rendering():
    pytest.importorskip("pvlib")
    from operators.demo_site.plan import make_plan

    try:
        plan = make_plan(PRESETS[Size.PAPER])
    except InputError:
        pytest.skip("bpy wheel (bundled HDRIs) not installed")
    assert plan.grid.counts == (21, 21) and plan.grid.n_points == 441
    assert len(plan.flight.centres) == 174 and len(plan.images) == 174
    assert np.abs(plan.flight.centres[:, :2]).max() <= 240 + 10


def test_an_existing_project_is_not_replaced_without_overwrite(tmp_path):
    from operators.demo_site import run_demo_site

    (tmp_path / "project.json").write_text("{}")
    with pytest.raises(InputError, match="already exists"):
        run_demo_site(tmp_path, PRESETS[Size.TINY])
    assert (tmp_path / "project.json").read_text() == "{}"


# ------------------------------------------------------------------ ground control points
def test_gcps_are_spread_on_free_ground_and_seeded(layout):
    from operators.demo_site import flight as fl
    from operators.demo_site import gcp
    from operators.reconstruct.align import collinearity

    o = PRESETS[Size.TINY]
    centres = fl.make_flight(o, datetime(2025, 4, 30, 20, 51, tzinfo=UTC)).centres
    g = gcp.plan_gcps(o, layout, centres)
    assert g.names == ("GCP1", "GCP2", "GCP3", "GCP4", "GCP5")
    xy = g.true_enu[:, :2]
    assert collinearity(g.true_enu) > 0.5  # spread in 2-D, not on a line
    assert np.abs(xy).max() < np.abs(centres[:, :2]).max()  # inside the flight footprint
    assert np.allclose(g.true_enu[:, 2], layout.height(xy[:, 0], xy[:, 1]) + gcp.TARGET_LIFT_M)
    t = layout.trees
    d = np.hypot(t[:, 0][None] - xy[:, :1], t[:, 1][None] - xy[:, 1:2])
    assert (d > t[:, 3][None]).all() and not layout.in_pond(xy[:, 0], xy[:, 1], grow=2.0).any()
    err = g.survey_enu - g.true_enu
    assert 0 < np.abs(err).max() < 5 * o.gcp_sigma_m
    assert np.array_equal(gcp.plan_gcps(o, layout, centres).survey_wgs84, g.survey_wgs84)
    v, f, white = gcp.marker_mesh(layout, g, o.gcp_marker_m)
    assert len(f) == 8 * 5 and white.sum() == 4 * 5 and np.ptp(v[:9, 0]) == pytest.approx(o.gcp_marker_m)


def test_gcp_clicks_are_the_projection_plus_noise_unless_hidden(layout):
    from operators.demo_site import flight as fl
    from operators.demo_site import gcp

    o = dataclasses.replace(PRESETS[Size.TINY], n_captures=4)
    f = fl.make_flight(o, datetime(2025, 4, 30, 20, 51, tzinfo=UTC))
    g = gcp.plan_gcps(o, layout, f.centres)
    images = [f"c{i}.png" for i in range(4)]
    ground = site_meshes.terrain_mesh(layout, 8.0)[:2]
    mask = fl.vehicle_mask(o.width, o.height, o.mask_elevation_deg)
    rows, dropped = gcp.observations(g, f.world_from_pano, f.centres, images, ground, mask, 0.5, 0)
    assert len(rows) == 20 and dropped == {"vehicle_mask": 0, "occluded": 0}
    for image, name, x, y in rows:
        i, j = images.index(image), g.names.index(name)
        true = equirect_px_from_dirs(f.world_from_pano[i].T @ (g.true_enu[j] - f.centres[i]), o.width, o.height)
        assert 0 < np.hypot(x - true[0], y - true[1]) < 3.0
    wall = np.array([[-500.0, -500, -10], [500, 500, -10], [0, 0, 200]])  # a sheet through everything
    hidden, d2 = gcp.observations(g, f.world_from_pano, f.centres, images, (wall, np.array([[0, 1, 2]])), mask, 0.5, 0)
    assert len(hidden) < 20 and d2["occluded"] == 20 - len(hidden)
    assert gcp.observations(g, f.world_from_pano, f.centres, images, ground, mask, 0.5, 0)[0] == rows
