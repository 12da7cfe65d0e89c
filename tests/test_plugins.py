"""A user's own controller, registered from a plugin file, flies in the same engine."""

from __future__ import annotations

from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.examples import FOLDER as EXAMPLES

runner = CliRunner()
EXAMPLE = str(EXAMPLES / "pd_controller.py")


def test_example_plugin_runs_in_compare_and_run(tmp_path):
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["compare", "scenario2", "--plugin", EXAMPLE, "--controllers",
                              "bsc,pd", "--duration", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    metrics = (out / "metrics.csv").read_text()
    assert "pd" in metrics and (out / "figures" / "scenario2_states.png").is_file()
    res = runner.invoke(app, ["run", "scenario2", "--plugin", EXAMPLE, "-c", "pd",
                              "--duration", "3", "--out", str(tmp_path / "run")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["rerun", str(tmp_path / "run"), "--plugin", EXAMPLE])
    assert res.exit_code == 0 and "identical, bit for bit" in res.output


def test_broken_plugins_are_refused(tmp_path):
    broken = tmp_path / "broken.py"
    broken.write_text("def oops(:\n")
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    for path, frag in ((broken, "failed to import: SyntaxError"),
                       (empty, "registered no controller"),
                       (tmp_path / "missing.py", "expected an existing Python file")):
        res = runner.invoke(app, ["run", "scenario2", "--plugin", str(path), "-c", "bsc",
                                  "--out", str(tmp_path / "o")])
        assert res.exit_code == 2, res.output
        assert frag in " ".join(res.output.split())
        assert not (tmp_path / "o").exists()
