"""Random command lines through the CLI: never a traceback, exit codes only 0, 1 and 2, and a
refused command writes nothing."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from quadrobust.cli import app

runner = CliRunner()
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

# `reproduce` is left out: with valid options it flies the whole chapter (tens of seconds);
# its bad options are covered in test_reproduce.py and test_trust.py
COMMANDS = ["run", "compare", "montecarlo", "sweep", "tune", "rerun", "show", "scenarios",
            "controllers", "init", "animate", "bogus"]
OPTIONS = ["--controller", "-c", "--controllers", "--gains", "--vehicle", "--duration",
           "--log-every", "--format", "--overwrite", "--runs", "--seed", "--study", "--threads",
           "--chunk", "--resume", "--param", "--metric", "--budget", "--popsize", "--plants",
           "--scenario", "--objective", "--export-every", "--tuned", "--plugin", "--parquet",
           "--runs", "--sampling", "--fps", "--speed", "--start", "--end", "--nonsense"]
VALUES = ["scenario2", "scenario1", "bsc", "smc", "pidsmc", "openloop", "0", "-1", "1", "2",
          "1e20", "99999999999999999999999", "nan", "inf", "-inf", "0.05", "csv", "csv,mat",
          "netcdf", "xls", "mass=0.4:0.6:2", "mass=1:0:0", "gains.K_P=-1:1:2", "x0_phi=0:9:2",
          "disturbance_scale=-1:1:2", "rmse_pos", "nope", "", "..", ".", "/", "bsc=nowhere.toml",
          "a\x00b", "ünïcode", "missing.toml", "--", "-", "study", "gains", "sobol", "x.gif"]

token = st.one_of(st.sampled_from(OPTIONS), st.sampled_from(VALUES),
                  st.text(alphabet="abc0123456789.-=:,/", max_size=8))


@FUZZ
@given(st.sampled_from(COMMANDS), st.lists(token, max_size=7))
def test_random_command_lines(tmp_path_factory, command, args):
    work = tmp_path_factory.mktemp("fuzz")
    out = work / "out"
    # a short duration keeps the examples that do run fast; an explicit --duration wins
    extra = [] if "--duration" in args or command not in (
        "run", "compare", "montecarlo", "sweep", "tune") else ["--duration", "0.05"]
    here = os.getcwd()
    os.chdir(work)  # a relative path in the command line (init FILE) lands in work, never here
    try:
        res = runner.invoke(app, [command, *args, *extra, "--out", str(out)],
                            catch_exceptions=True)
    finally:
        os.chdir(here)
    assert res.exception is None or isinstance(res.exception, SystemExit), (
        command, args, repr(res.exception))
    assert res.exit_code in (0, 1, 2), (command, args, res.exit_code, res.output)
    if res.exit_code == 2:
        assert not out.exists(), (command, args)
        assert [p.name for p in work.iterdir()] == [], (command, args)
