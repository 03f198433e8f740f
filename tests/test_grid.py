"""Grid spec: index ↔ position, cells, bilinear/trilinear weights (paper Eq. 6)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrgrid.errors import InputError
from mrgrid.grid import GridSpec

finite = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
spacing = st.floats(0.5, 200.0, allow_nan=False)


@st.composite
def grids(draw, three_d=None):
    nx, ny = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    is3d = draw(st.booleans()) if three_d is None else three_d
    if is3d:
        steps = draw(st.lists(st.floats(1.0, 50.0), min_size=1, max_size=4))
        z0 = draw(st.floats(0.0, 100.0))
        levels = tuple(np.cumsum([z0, *steps]).tolist())
    else:
        levels = (draw(st.floats(0.0, 200.0)),)
    return GridSpec(origin=(draw(finite), draw(finite)), spacing=(draw(spacing), draw(spacing)),
                    counts=(nx, ny), levels=levels)


@st.composite
def grid_and_point(draw, inside=True):
    g = draw(grids())
    lo, hi = g.bounds()
    margin = 0.0 if inside else 100.0
    p = [draw(st.floats(lo[a] - margin, hi[a] + margin)) for a in range(3)]
    return g, np.array(p)


def test_paper_grid_is_21_by_21():
    g = GridSpec.centred((400, 400), 20.0, 50.0)
    assert g.shape == (21, 21, 1) and g.n_points == 441 and g.n_neighbours == 4
    np.testing.assert_allclose(g.position(0), [-200, -200, 50])
    np.testing.assert_allclose(g.position(440), [200, 200, 50])
    np.testing.assert_allclose(g.position(g.index(10, 10)), [0, 0, 50])


def test_paper_3d_grid_has_8_neighbours():
    g = GridSpec.centred((400, 400), 40.0, (10.0, 30.0, 50.0))
    assert g.shape == (11, 11, 3) and g.is_3d and g.n_neighbours == 8
    c = g.cell((5.0, -7.0, 20.0))
    assert len(c.indices) == 8 and math.isclose(sum(c.weights), 1.0)


@given(grids())
def test_index_roundtrip(g):
    for n in range(g.n_points):
        assert g.index(*g.ijk(n)) == n
    with pytest.raises(IndexError):
        g.ijk(g.n_points)


@settings(max_examples=300)
@given(grid_and_point(inside=False))
def test_weights_nonnegative_sum_to_one_and_reproduce_clamped_position(gp):
    g, p = gp
    c = g.cell(p)
    w = np.array(c.weights)
    assert len(w) == g.n_neighbours
    assert np.all(w >= 0) and math.isclose(w.sum(), 1.0, rel_tol=1e-12)
    corners = np.stack([g.position(i) for i in c.indices])
    q = g.clamp(p)
    scale = max(1.0, float(np.abs(q).max()))
    np.testing.assert_allclose(w @ corners, q, atol=1e-9 * scale)
    assert g.contains(q)


@given(grids())
def test_weight_is_one_at_every_grid_point(g):
    for n in range(g.n_points):
        c = g.cell(g.position(n))
        pairs = list(zip(c.indices, c.weights, strict=True))
        # an axis with one point repeats that corner with weight 0, so sum per index
        assert sum(w for i, w in pairs if i == n) == pytest.approx(1.0)
        assert sum(w for i, w in pairs if i != n) == pytest.approx(0.0, abs=1e-12)
        assert g.nearest(g.position(n)) == n


def test_outside_point_is_clamped_to_the_boundary():
    g = GridSpec(origin=(0, 0), spacing=(10, 10), counts=(3, 3), levels=(50,))
    assert not g.contains((-5.0, 25.0))
    c = g.cell((-5.0, 25.0, 999.0))  # z ignored on a 2D grid
    np.testing.assert_allclose(g.clamp((-5.0, 25.0, 999.0)), [0, 20, 50])
    assert c.weights[c.indices.index(g.index(0, 2))] == pytest.approx(1.0)


def test_bilinear_centre_of_cell():
    g = GridSpec(origin=(0, 0), spacing=(10, 20), counts=(2, 2), levels=(5,))
    c = g.cell((5.0, 10.0))
    assert c.weights == pytest.approx((0.25, 0.25, 0.25, 0.25))
    c = g.cell((2.5, 0.0))
    assert c.weights == pytest.approx((0.75, 0.25, 0.0, 0.0))


@pytest.mark.parametrize(
    "d, field",
    [
        ({"origin": [0, 0], "spacing": [float("nan"), 1], "counts": [2, 2]}, "grid.spacing"),
        ({"origin": [0, 0], "spacing": [1, 1], "counts": [0, 2]}, "grid.counts"),
        ({"origin": [0, 0], "spacing": [1, 1], "counts": [2.5, 2]}, "grid.counts"),
        ({"origin": [0, 0], "spacing": [-1, 1], "counts": [2, 2]}, "grid.spacing"),
        ({"origin": [0], "spacing": [1, 1], "counts": [2, 2]}, "grid.origin"),
        ({"spacing": [1, 1], "counts": [2, 2]}, "grid.origin"),
        ({"origin": [0, 0], "spacing": [1, 1], "counts": [2, 2], "levels": [50, 40]}, "grid.levels"),
        ({"origin": [0, 0], "spacing": [1, 1], "counts": [2, 2], "levels": []}, "grid.levels"),
    ],
)
def test_bad_grid_dicts_name_the_field(d, field):
    with pytest.raises(InputError) as e:
        GridSpec.from_dict(d, source="x/manifest.json")
    assert e.value.field == field and "x/manifest.json" in str(e.value)


@given(grids())
def test_dict_roundtrip(g):
    assert GridSpec.from_dict(g.to_dict()) == g
