"""Panorama poses file: round trip and errors naming the field."""

import json

import numpy as np
import pytest

from mrgrid.errors import InputError
from mrgrid.poses import PanoPose, PoseSet


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_roundtrip(tmp_path):
    ps = PoseSet([PanoPose("inputs/captures/c000.png", _rz(0.3), np.array([1.0, 2, 50]), "2026-05-01T02:30:00Z"),
                  PanoPose("inputs/captures/c001.png", None, None)], source="truth")
    back = PoseSet.read(ps.write(tmp_path / "poses.json"))
    assert [p.registered for p in back.panoramas] == [True, False]
    np.testing.assert_allclose(back.panoramas[0].rotation, _rz(0.3))
    assert back.by_image()["inputs/captures/c000.png"].time_utc == "2026-05-01T02:30:00Z"
    assert len(back.registered()) == 1 and back.source == "truth"


@pytest.mark.parametrize("bad, field", [
    ({"rotation": (2 * np.eye(3)).tolist()}, "panoramas[0].rotation"),
    ({"rotation": np.diag([1.0, 1, -1]).tolist()}, "panoramas[0].rotation"),
    ({"centre": [0, 0]}, "panoramas[0].centre"),
])
def test_bad_pose_names_field(tmp_path, bad, field):
    d = PoseSet([PanoPose("a.png", np.eye(3), np.zeros(3))]).to_dict()
    d["panoramas"][0].update(bad)
    f = tmp_path / "poses.json"
    f.write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        PoseSet.read(f)
    assert e.value.field == field and str(f) in str(e.value)


def test_missing_file_says_what_to_run(tmp_path):
    with pytest.raises(InputError, match="mrgrid reconstruct"):
        PoseSet.read(tmp_path / "poses.json")
