"""Atomic writes: nothing under the final name until the write completed."""

import pytest

from mrgrid.atomic import (
    TEMP_MARK,
    atomic_path,
    clean_stale_temps,
    sha256_file,
    write_json,
    write_text,
)


def test_failed_write_leaves_target_untouched(tmp_path):
    target = tmp_path / "a" / "out.txt"
    write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            assert tmp.suffix == ".txt" and tmp.parent == target.parent
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert not list(target.parent.glob(f"*{TEMP_MARK}*"))


def test_json_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        write_json(tmp_path / "x.json", {"v": float("nan")})
    assert not (tmp_path / "x.json").exists()


def test_clean_stale_temps_and_checksum(tmp_path):
    (tmp_path / f".x{TEMP_MARK}-1.exr").write_bytes(b"junk")
    write_text(tmp_path / "keep.txt", "abc")
    assert len(clean_stale_temps(tmp_path)) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]
    assert sha256_file(tmp_path / "keep.txt") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"


def test_clean_stale_temps_removes_folders_and_leaves_links_and_skipped_folders(tmp_path):
    root, outside = tmp_path / "p", tmp_path / "elsewhere"
    for d in (root / "a" / "b", root / "evaluation", outside):
        d.mkdir(parents=True)
    (root / "a" / "b" / f".v{TEMP_MARK}-2.exr").write_bytes(b"junk")
    (root / "a" / f".colmap{TEMP_MARK}-x").mkdir()
    (root / "a" / f".colmap{TEMP_MARK}-x" / "db").write_bytes(b"junk")
    (root / "evaluation" / f".r{TEMP_MARK}-3.png").write_bytes(b"a live evaluate's")
    (outside / f".o{TEMP_MARK}-4.png").write_bytes(b"another project's")
    (root / "inputs").symlink_to(outside, target_is_directory=True)
    removed = clean_stale_temps(root, skip=("evaluation",))
    assert sorted(p.name for p in removed) == [f".colmap{TEMP_MARK}-x", f".v{TEMP_MARK}-2.exr"]
    assert (root / "evaluation" / f".r{TEMP_MARK}-3.png").exists() and (outside / f".o{TEMP_MARK}-4.png").exists()


def test_outputs_get_umask_permissions_not_0600(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        p = write_text(tmp_path / "x.txt", "x")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o644
