"""Project folder, step registry, `mrgrid run` skipping, options → CLI flags, progress."""

import io
import json

import pytest

from mrgrid import steps
from mrgrid.cli import main
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.options import field_docs, options_from_dict, options_to_dict
from mrgrid.progress import Cancelled, Progress, parse_progress_line
from mrgrid.project import FOLDERS, Project, ProjectSettings, Site
from tests.helpers import fake_step

FAKE = steps.StepInfo(
    name="fake", summary="a test step", run="tests.helpers.fake_step:run_fake",
    status="tests.helpers.fake_step:fake_status", options="tests.helpers.fake_step:FakeOptions",
)


@pytest.fixture
def project(tmp_path):
    settings = ProjectSettings("t", Site(34.69, 135.80, 60.0, "2026-05-01T02:30:00Z"),
                               GridSpec.centred((20, 20), 10, 50))
    return Project(tmp_path / "p").create(settings)


@pytest.fixture
def fake_registered(monkeypatch):
    monkeypatch.setattr(steps, "STEPS", [FAKE])
    fake_step.RUNS.clear()
    return FAKE


def test_create_makes_the_layout_and_roundtrips(project):
    for role, rel in FOLDERS.items():
        assert (project.root / rel).is_dir() == (role != "truth")
    s = project.load()
    assert s.grid.n_points == 9 and s.site.lat_deg == pytest.approx(34.69)
    with pytest.raises(InputError, match="already exists"):
        project.save(s)


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.pop("format"), "format"),
        (lambda d: d.update(version="2.0"), "version"),
        (lambda d: d["site"]["origin_wgs84"].update(lat_deg=91), "site.origin_wgs84.lat_deg"),
        (lambda d: d["site"].update(capture_time_utc="yesterday"), "site.capture_time_utc"),
        (lambda d: d["grid"].update(counts=[0, 3]), "grid.counts"),
    ],
)
def test_bad_project_json_names_file_and_field(project, mutate, field):
    d = json.loads(project.settings_file.read_text())
    mutate(d)
    project.settings_file.write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        project.load()
    assert e.value.field == field and str(project.settings_file) in str(e.value)


def test_nan_in_project_json_is_refused(project):
    text = project.settings_file.read_text().replace('"height_m": 60.0', '"height_m": NaN')
    project.settings_file.write_text(text)
    with pytest.raises(InputError, match="NaN"):
        project.load()


def test_run_skips_complete_steps_and_resumes(project, fake_registered):
    ev = steps.run_pipeline(project, progress_mode="none")
    assert [(e.step, e.action) for e in ev] == [("fake", "ran")]
    assert json.loads(project.report_path("fake").read_text())["units"] == 3
    ev = steps.run_pipeline(project, progress_mode="none")
    assert [(e.step, e.action) for e in ev] == [("fake", "skipped")]
    project.path("sky", "unit1.txt").unlink()  # damaged output → the step runs again
    ev = steps.run_pipeline(project, progress_mode="none")
    assert ev[0].action == "ran" and project.path("sky", "unit1.txt").exists()
    assert fake_step.RUNS == ["x", "x"]


def test_step_options_come_from_project_json(project, fake_registered):
    s = project.load()
    s.steps["fake"] = {"units": 2, "label": "from-json"}
    project.save(s, overwrite=True)
    steps.run_pipeline(project, progress_mode="none")
    assert fake_step.RUNS == ["from-json"]
    assert not project.path("sky", "unit2.txt").exists()
    s.steps["fake"] = {"unitz": 2}
    project.save(s, overwrite=True)
    with pytest.raises(InputError, match="unitz"):
        steps.run_pipeline(project, progress_mode="none")


def test_unavailable_step_is_reported_not_run(project, monkeypatch):
    missing = steps.StepInfo("ghost", "", "no_such_module_xyz:run", "no_such_module_xyz:s",
                             "no_such_module_xyz:O", needs=("no_such_module_xyz",))
    monkeypatch.setattr(steps, "STEPS", [missing])
    assert [e.action for e in steps.run_pipeline(project)] == ["unavailable"]


def test_step_cli_flags_derive_from_options(project, fake_registered, capsys):
    assert main(["fake", str(project.root), "--units", "1", "--label", "cli", "--progress", "none"]) == 0
    assert fake_step.RUNS == ["cli"]
    assert main(["run", str(project.root), "--progress", "none"]) == 0
    assert "skipped" not in capsys.readouterr().out  # units=3 from defaults: 2 missing → ran
    with pytest.raises(SystemExit) as e:
        main(["run", str(project.root), "--only", "nope"])
    assert e.value.code == 2


def test_field_docs_and_dict_roundtrip():
    docs = field_docs(fake_step.FakeOptions)
    assert docs["units"] == "How many output files to write."
    o = options_from_dict(fake_step.FakeOptions, {"units": 5})
    assert options_to_dict(o) == {"units": 5, "label": "x", "fail_at": -1}
    with pytest.raises(InputError, match="units"):
        options_from_dict(fake_step.FakeOptions, {"units": "many"}, source="project.json")


def test_progress_lines_parse_and_cancel():
    buf = io.StringIO()
    p = Progress("bake", 4, mode="lines", stream=buf)
    p.advance()
    fields = parse_progress_line(buf.getvalue().splitlines()[-1])
    assert fields["step"] == "bake" and fields["done"] == "1" and fields["total"] == "4"
    seen = []
    p.callback = lambda d, t: seen.append((d, t))
    p.cancel_event.set()
    with pytest.raises(Cancelled, match="2/4"):
        p.advance()
    assert seen == [(2, 4)]


def test_cli_bad_input_is_one_line_exit_1(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nowhere")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a mrgrid project" in err[0] and "Traceback" not in err[0]


def test_init_refuses_to_overwrite(tmp_path, capsys):
    args = ["init", str(tmp_path / "p"), "--lat", "34.69", "--lon", "135.8", "--size", "40", "40", "--spacing", "20"]
    assert main(args) == 0
    assert "3×3×1 grid" in capsys.readouterr().out
    assert main(args) == 1
    assert "already exists" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--altitude", "10", "30", "50"]) == 0
    assert Project(tmp_path / "p").load().grid.is_3d


def test_every_command_has_help(capsys):
    from mrgrid.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"demo", "init", "run", "validate"} <= set(sub.choices)
    for name in sub.choices:
        with pytest.raises(SystemExit) as e:
            main([name, "--help"])
        assert e.value.code == 0, name
        assert "usage: mrgrid" in capsys.readouterr().out


def test_every_registered_step_resolves_and_documents_every_option():
    import dataclasses

    assert [s.name for s in steps.STEPS] == ["reconstruct", "complete-sky", "resample", "bake", "simplify", "package"]
    for info in steps.STEPS:
        assert callable(info.load("run")) and callable(info.load("status"))
        cls = info.load("options")
        docs = field_docs(cls)
        undocumented = [f.name for f in dataclasses.fields(cls) if f.init and not docs.get(f.name)]
        assert not undocumented, f"{info.name}: options without a docstring: {undocumented}"
