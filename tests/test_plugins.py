"""A user's own controller, registered from a plugin file, flies in the same engine."""

from __future__ import annotations

import pytest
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


BROKEN_PARTS = {
    "lane_group": ("bsc", "lane_group=lambda g: [0] * len(g)", "montecarlo",
                   "controller 'broken': lane_group(gains) must return a NumPy array of 8 whole "
                   "numbers, one per run; got list"),
    "design": ("lqr", "design=lambda g, nominal: np.array([np.nan])", "compare",
               "controller 'broken': design(gains, nominal) must return a non-empty 1-D float64 "
               "array of finite values"),
}


@pytest.mark.parametrize("part", list(BROKEN_PARTS))
def test_a_plugin_part_that_returns_what_the_engine_cannot_use_exits_2_naming_it(
        tmp_path, isolated_registry, part):
    """A plugin law whose lane_group answers a list (not one whole number per run in a NumPy
    array), or whose design gives a NaN gain, stops the job with exit 2, a message naming the
    controller and the function, and no output folder: a plugin is the user's input, not the
    package's fault."""
    # the broken law stays out of the registry later tests see (conftest: isolated_registry)
    base, change, command, says = BROKEN_PARTS[part]
    plugin = tmp_path / "broken.py"
    plugin.write_text(
        "from dataclasses import replace\n"
        "import numpy as np\n"
        "from quadrobust.control.contract import get_controller, register_controller\n"
        f"register_controller(replace(get_controller('{base}'), name='broken', {change}))\n")
    study = tmp_path / "mass.toml"
    study.write_text("[vehicle]\nmass = { relative = 0.1 }\n")
    out = tmp_path / "out"
    args = ["--runs", "8", "--study", str(study)] if command == "montecarlo" else ["--no-figures"]
    res = runner.invoke(app, [command, "scenario2", "--plugin", str(plugin), "--controllers",
                              "broken", "--duration", "1", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert says in " ".join(res.output.split())
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == \
        ["broken.py", "mass.toml"]
