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


# --- review of the 0.8.0 inputs (tests/test_init.py) -----------------------------------------

def test_a_long_valid_name_is_written_and_an_overlong_one_refused_with_exit_2(tmp_path):
    """A 250-byte name is legal: the temporary name must not be longer than FILE's (it was
    `.NAME.PID.tmp`, over 255 bytes, exit 74). A name over the limit is bad input (exit 2)."""
    ok = tmp_path / ("x" * 245 + ".toml")
    res = _init("scenario", str(ok))
    assert res.exit_code == 0, res.output
    assert ok.is_file()
    bad = tmp_path / ("y" * 300 + ".toml")
    res = _init("scenario", str(bad))
    assert res.exit_code == 2 and "error: FILE: " in res.output and "at most 255" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [ok.name]


@pytest.mark.parametrize("special", ["/dev/null", "fifo"])
def test_a_device_or_fifo_says_never_replaced_at_once(special, tmp_path):
    """Not "exists; pass --overwrite" first, to then refuse it with --overwrite."""
    import os

    path = special
    if special == "fifo":
        path = str(tmp_path / "fifo")
        os.mkfifo(path)
    for extra in ([], ["--overwrite"]):
        res = _init("scenario", path, *extra)
        assert res.exit_code == 2 and "not a regular file" in res.output, res.output


def test_the_shipped_template_itself_is_never_the_destination():
    from quadrobust.cli.init import template_path

    source = template_path("scenario", None)
    before = source.stat()
    res = _init("scenario", str(source), "--overwrite")
    assert res.exit_code == 2 and "the template shipped in the package" in res.output
    assert source.stat().st_ino == before.st_ino


def test_a_newline_in_the_name_is_shown_escaped(tmp_path):
    path = tmp_path / "a\nwrote evil.toml"
    res = _init("scenario", str(path))
    assert res.exit_code == 0 and path.is_file()
    assert "a\\nwrote evil.toml" in res.output and "\nwrote evil" not in res.output


def test_a_planted_link_at_the_old_temporary_name_is_not_followed(tmp_path, monkeypatch):
    """The temporary file is created O_EXCL under a random name: a link planted at the name
    the old code used (`.NAME.PID.tmp`) is left alone, and so is its target."""
    import os

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / f".s.toml.{os.getpid()}.tmp").symlink_to(victim)
    assert _init("scenario", str(tmp_path / "s.toml")).exit_code == 0
    assert victim.read_text() == "precious\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".quadrobust-init-")]


def test_a_file_appearing_after_the_check_is_not_replaced(tmp_path, monkeypatch):
    from quadrobust.cli import init as I

    path = tmp_path / "s.toml"
    real = I.check_destination

    def check_then_race(p, overwrite, source=None):
        real(p, overwrite, source)
        p.write_text("theirs\n")

    monkeypatch.setattr(I, "check_destination", check_then_race)
    res = _init("scenario", str(path))
    assert res.exit_code == 2 and "appeared" in res.output
    assert path.read_text() == "theirs\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_overwrite_of_a_hard_link_leaves_the_other_name_untouched(tmp_path):
    orig = tmp_path / "orig.toml"
    orig.write_text("mine\n")
    (tmp_path / "hard.toml").hardlink_to(orig)
    assert _init("scenario", str(tmp_path / "hard.toml"), "--overwrite").exit_code == 0
    assert orig.read_text() == "mine\n"
    assert "[scenario]" in (tmp_path / "hard.toml").read_text()
