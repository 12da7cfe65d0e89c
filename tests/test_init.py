"""`quadrobust init KIND FILE` writes templates that load as they are (cli/init.py)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.cli.init import KINDS
from quadrobust.control.contract import controller_names

runner = CliRunner()


def _init(*args: str):
    return runner.invoke(app, ["init", *args], catch_exceptions=False)


def _loads(kind: str, path, tmp_path) -> None:
    """Each template through the loader its command uses."""
    if kind == "scenario":
        from quadrobust.scenario.config import load_scenario

        assert load_scenario(str(path)).config.scenario.name == "my_helix"
    elif kind == "study":
        from quadrobust.analysis.study_config import load_study

        study = load_study(str(path))
        assert study.vehicle and study.failure.max_rmse_pos == 0.5  # it varies something
    elif kind == "objective":
        from quadrobust.analysis.tuning import load_objective

        assert load_objective(str(path)).feasibility == 10.0
    elif kind == "cluster":
        from quadrobust.cluster.spec import parse_cluster

        assert parse_cluster(str(path)).jobqueue.system == "slurm"
    elif kind == "gains":
        from quadrobust.experiments.study import parse_gains

        assert parse_gains([f"bsc={path}"], ["bsc"])["bsc"] is not None
    else:  # the examples are Python: they compile, and the plugin registers its controller
        compile(path.read_text(encoding="utf-8"), str(path), "exec")
        if kind == "plugin":
            from quadrobust.control.contract import load_plugin

            load_plugin(str(path))
            assert "pd" in controller_names()


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_template_loads_as_written(kind, tmp_path):
    path = tmp_path / f"my_{kind}.{'py' if kind in ('plugin', 'python-control') else 'toml'}"
    res = _init(kind, str(path))
    assert res.exit_code == 0, res.output
    assert f"wrote {path}" in res.output
    text = path.read_text(encoding="utf-8")
    assert text.count("#") >= 5  # commented
    _loads(kind, path, tmp_path)


@pytest.mark.parametrize("controller", ["smc", "pidsmc", "lqr", "stsmc"])
def test_init_gains_copies_the_chosen_controllers_defaults(controller, tmp_path):
    from quadrobust.experiments.study import parse_gains

    path = tmp_path / "g.toml"
    assert _init("gains", str(path), "--controller", controller).exit_code == 0
    assert f'name = "{controller}"' in path.read_text()
    parse_gains([f"{controller}={path}"], [controller])


@pytest.mark.parametrize("args, where, what", [
    (["bogus", "x.toml"], "KIND", "choose from scenario, study, gains"),
    (["gains", "g.toml", "--controller", "nope"], "--controller", "no shipped gains file"),
    (["study", "s.toml", "--controller", "bsc"], "--controller", "only `init gains`"),
    (["scenario", "missing/s.toml"], "FILE", "does not exist"),
    (["scenario", "."], "FILE", "is a folder"),
])
def test_bad_input_exits_2_names_the_argument_and_writes_nothing(args, where, what, tmp_path,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = _init(*args)
    assert res.exit_code == 2
    assert f"error: {where}: " in res.output and what in res.output
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_kept_unless_overwrite(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("mine\n")
    res = _init("scenario", str(path))
    assert res.exit_code == 2 and "exists" in res.output and "--overwrite" in res.output
    assert path.read_text() == "mine\n"
    assert _init("scenario", str(path), "--overwrite").exit_code == 0
    assert "[scenario]" in path.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]  # no temporary left


def test_a_symbolic_link_is_never_replaced(tmp_path):
    target = tmp_path / "precious.toml"
    target.write_text("precious\n")
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    res = _init("scenario", str(link), "--overwrite")
    assert res.exit_code == 2 and "not a regular file" in res.output
    assert target.read_text() == "precious\n" and link.is_symlink()
