"""The bad-input corpus (``tests/helpers/bad_inputs.py``, ``docs/bad-inputs.md``): each case runs the command
line in-process on a copy of a valid project or dataset with one input corrupted, and must exit ≠ 0 with one
line naming the file (or option) and what is wrong, no traceback, and nothing written or recorded."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from mrgrid.cli import main
from tests.helpers.bad_inputs import (
    CASES,
    CATEGORIES,
    DOC,
    TABLE_END,
    TABLE_START,
    by_category,
    markdown_table,
)
from tests.helpers.bad_inputs_base import READERS, Case, make_base_dataset, make_site

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> dict[str, Path]:
    """The cheap valid bases, made once for the module (``tests/helpers/bad_inputs_base.py``)."""
    root = tmp_path_factory.mktemp("bad_inputs")
    return {"site": make_site(root / "site"), "dataset": make_base_dataset(root / "dataset")}


def _copy(case: Case, bases: dict[str, Path], request, dst: Path) -> Path:
    if case.base == "tiny":  # only what reconstruct reads: project.json and inputs/ (no truth/, no virtual model)
        src = request.getfixturevalue("tiny_site_master").root
        dst.mkdir()
        shutil.copy2(src / "project.json", dst / "project.json")
        shutil.copytree(src / "inputs", dst / "inputs", ignore=shutil.ignore_patterns("virtual"))
        return dst
    return Path(shutil.copytree(bases[case.base], dst))


def snapshot(root: Path) -> dict[str, tuple[int, int] | None]:
    """{relative path: (size, mtime_ns)} of every file, {relative path: None} of every folder."""
    out: dict[str, tuple[int, int] | None] = {}
    for p in sorted(root.rglob("*")):
        st = p.stat()
        out[p.relative_to(root).as_posix()] = None if p.is_dir() else (st.st_size, st.st_mtime_ns)
    return out


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse: a bad command line
        return int(exc.code or 0)


def error_line(case: Case, err: str) -> str:
    """The one line that reports the error; anything else on stderr fails the case."""
    lines = [line for line in err.splitlines() if line.strip()]
    if case.exit_code == 2:  # argparse: its usage, then one "mrgrid <command>: error: ..." line
        errors = [line for line in lines if ": error: " in line]
        assert len(errors) == 1 and lines[-1] == errors[0], lines
        assert lines[0].startswith("usage: ") and all(line.startswith(" ") for line in lines[1:-1]), lines
        return errors[0]
    assert len(lines) == 1, lines
    if case.step != "validate":  # validate prints its problems as FILE: FIELD: what (no prefix)
        assert lines[0].startswith("mrgrid: error: "), lines
    return lines[0]


def _params() -> list:
    return [pytest.param(c, id=c.id, marks=[pytest.mark.xfail(strict=True, reason=c.xfail)] if c.xfail else [])
            for c in CASES]


@pytest.mark.parametrize("case", _params())
def test_bad_input_fails_with_one_line_and_writes_nothing(case: Case, bases, request, tmp_path, capsys):
    root = _copy(case, bases, request, tmp_path / "p")
    case.make(root)
    before = snapshot(root)
    capsys.readouterr()
    rc = _run(case.argv(root))
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, err
    assert rc == case.exit_code, err
    line = error_line(case, err)
    assert re.search(case.expect, line), line
    assert case.names in line, f"the line does not name {case.names!r}: {line}"
    assert snapshot(root) == before, "the failed command wrote or recorded something"


def test_the_corpus_covers_every_category_step_and_format():
    assert len(CASES) >= 40 and len({c.id for c in CASES}) == len(CASES)
    assert all(n >= 2 for n in by_category().values()), by_category()
    assert {c.category for c in CASES} == set(CATEGORIES)
    steps = {"demo-site", "reconstruct", "complete-sky", "resample", "bake", "simplify", "package", "render", *READERS}
    assert {c.step for c in CASES} == steps
    for c in CASES:
        re.compile(c.expect)


def test_the_docs_table_is_the_corpus():
    text = (ROOT / DOC).read_text(encoding="utf-8")
    table = text.split(TABLE_START, 1)[1].split(TABLE_END, 1)[0].strip()
    assert table == markdown_table(), f"regenerate the table in {DOC} from tests.helpers.bad_inputs.markdown_table()"
