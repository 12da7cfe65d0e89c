"""Trust: quadrobust never deletes what it did not write, one writer per output, names from
files never choose paths, a resumed job is the job that was started, write faults and signals
end cleanly (docs/reliability.md, promises 11-17)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import hover_plugin, wait_for_chunks
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.io.resumable import partial_folder

runner = CliRunner()
QUICK = ["scenario2", "-c", "bsc", "--duration", "0.2"]


def _run(args: list[str]):
    return runner.invoke(app, args, catch_exceptions=False)


def _flat(res) -> str:
    return " ".join(res.output.split())


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


# --- 1. never delete what quadrobust did not write -------------------------------------------


def test_overwrite_replaces_only_what_quadrobust_completed(tmp_path):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("years of work")
    before = _tree(thesis)
    res = _run(["run", *QUICK, "--out", str(thesis), "--overwrite"])
    assert res.exit_code == 2 and "not replaced" in _flat(res) and "COMPLETE" in _flat(res)
    assert _tree(thesis) == before
    # a folder with a forged marker but no manifest is not quadrobust's either
    (thesis / "COMPLETE").write_text("complete\n")
    res = _run(["run", *QUICK, "--out", str(thesis), "--overwrite"])
    assert res.exit_code == 2 and _tree(thesis)["chapter1.tex"] == b"years of work"

    out = tmp_path / "run"
    assert _run(["run", *QUICK, "--out", str(out)]).exit_code == 0
    assert (out / "MANIFEST.json").is_file()
    # a file the user added, or a file changed after quadrobust wrote it, blocks the overwrite
    (out / "notes.txt").write_text("mine")
    res = _run(["run", *QUICK, "--out", str(out), "--overwrite"])
    assert res.exit_code == 2 and "notes.txt" in _flat(res) and (out / "notes.txt").is_file()
    (out / "notes.txt").unlink()
    (out / "gains.toml").write_text((out / "gains.toml").read_text() + "# my edit\n")
    res = _run(["run", *QUICK, "--out", str(out), "--overwrite"])
    assert res.exit_code == 2 and "gains.toml was changed" in _flat(res)
    assert "# my edit" in (out / "gains.toml").read_text()
    # an untouched quadrobust folder is replaced, and nothing is left beside it
    (out / "gains.toml").write_text((out / "gains.toml").read_text().replace("# my edit\n", ""))
    res = _run(["run", "scenario2", "-c", "pidsmc", "--duration", "0.2", "--out", str(out),
                "--overwrite"])
    assert res.exit_code == 0, res.output
    assert 'controller = "pidsmc"' in (out / "run.toml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "thesis"]


def test_overwrite_refuses_cwd_ancestors_inputs_and_links(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    scen = work / "inputs" / "s.toml"
    scen.parent.mkdir()
    from quadrobust.scenario.config import builtin_dir

    scen.write_text((builtin_dir() / "scenario2.toml").read_text())
    monkeypatch.chdir(work)
    before = _tree(tmp_path)
    for out, fragment in ((".", "current directory"), ("/", "current directory"),
                          ("x/..", "current directory"), (str(tmp_path), "current directory"),
                          ("inputs", "holds an input")):
        res = _run(["run", str(scen), "-c", "bsc", "--duration", "0.2", "--out", out,
                    "--overwrite"])
        assert res.exit_code == 2 and fragment in _flat(res), (out, res.output)
    dangling = work / "dangling"
    dangling.symlink_to(work / "nowhere")
    res = _run(["run", *QUICK, "--out", str(dangling)])
    assert res.exit_code == 2 and "symbolic link" in _flat(res) and "does not exist" in _flat(res)
    dangling.unlink()
    assert _tree(tmp_path) == before


def test_output_that_cannot_be_written_is_refused_before_the_run(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = _run(["run", *QUICK, "--out", str(blocker / "sub" / "out")])
    assert res.exit_code == 2 and "is not a folder" in _flat(res)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_folder_that_appears_during_the_run_is_never_replaced(tmp_path):
    from quadrobust.errors import PublishError
    from quadrobust.experiments.reproduce import run_compare

    out = tmp_path / "cmp"
    for content in ("precious", None):  # a folder with a file, then an empty folder
        def appear(done, total, what, content=content):
            if done == 0 and not out.exists():
                out.mkdir()
                if content:
                    (out / "precious.txt").write_text(content)

        with pytest.raises(PublishError) as info:
            run_compare("scenario2", ["bsc"], out, {}, None, 0.2, progress=appear,
                        with_figures=False)
        kept = Path(str(info.value).split("kept at ")[1].split(";")[0].strip())
        assert kept.is_dir() and (kept / "COMPLETE").is_file() and (kept / "metrics.csv").is_file()
        assert kept.name.startswith("cmp.kept-")
        assert sorted(p.name for p in out.iterdir()) == (["precious.txt"] if content else [])
        if content:
            assert (out / "precious.txt").read_text() == "precious"
        import shutil

        shutil.rmtree(kept)
        shutil.rmtree(out)
    assert [p.name for p in tmp_path.iterdir()] == []  # no temporary folder or lock left


def test_rename_noreplace_fails_on_an_existing_empty_folder(tmp_path):
    from quadrobust.io.folder import rename_noreplace

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with pytest.raises(FileExistsError):
        rename_noreplace(tmp_path / "a", tmp_path / "b")
    rename_noreplace(tmp_path / "a", tmp_path / "c")
    assert (tmp_path / "c").is_dir() and not (tmp_path / "a").exists()


# --- 2. one writer per output -----------------------------------------------------------------


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "quadrobust.cli", *args]


def test_two_processes_racing_for_one_output(tmp_path):
    out = tmp_path / "race"
    procs = [subprocess.Popen(_cli("run", "scenario1", "-c", c, "--duration", "20", "--out",
                                   str(out)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for c in ("bsc", "pidsmc")]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert codes == [0, 2], results
    winner = [i for i, r in enumerate(results) if r[0] == 0][0]
    loser = results[1 - winner]
    assert "is running on this output" in " ".join(loser[2].split()) or "exists" in loser[2]
    assert f'controller = "{("bsc", "pidsmc")[winner]}"' in (out / "run.toml").read_text()
    assert (out / "COMPLETE").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["race"]


def test_resume_of_a_running_job_is_refused_and_changes_nothing(tmp_path):
    out = tmp_path / "mc"
    study = str(_study(tmp_path))
    proc = subprocess.Popen(_cli("montecarlo", "scenario1", "--controllers", "bsc", "--runs",
                                 "200", "--chunk", "2", "--duration", "20", "--threads", "1",
                                 "--study", study, "--out", str(out)), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_for_chunks(proc, out, 1)
        job = (partial_folder(out) / "job.json").read_bytes()
        for args in (["montecarlo", "--resume", str(out)],
                     ["montecarlo", "scenario1", "--study", study, "--out", str(out),
                      "--overwrite"]):
            res = _run(args)
            assert res.exit_code == 2 and "is running on this output" in _flat(res), res.output
        assert (partial_folder(out) / "job.json").read_bytes() == job
    finally:
        proc.kill()
        proc.wait()


# --- 4. names from files never choose paths --------------------------------------------------


def test_scenario_names_cannot_escape_the_output(tmp_path, make_scenario):
    inside = tmp_path / "deep" / "deeper"
    inside.mkdir(parents=True)
    for name in ("../../escaped", "a/b\\\\c"):  # the second is a/b\c in TOML
        scen = make_scenario(name="s", duration=0.2)
        text = scen.read_text().replace('name = "s"', f'name = "{name}"')
        scen.write_text(text)
        out = inside / "cmp"
        res = _run(["compare", str(scen), "--controllers", "bsc", "--out", str(out)])
        assert res.exit_code == 0, res.output
        written = {p.resolve() for p in tmp_path.rglob("*")} - {scen.resolve()}
        assert all(out.resolve() in p.parents or p == out.resolve() or p in
                   (inside.resolve(), inside.parent.resolve()) for p in written), written
        assert len(list((out / "runs").iterdir())) == 1
        import shutil

        shutil.rmtree(out)


def test_two_names_that_collide_are_refused(tmp_path):
    from quadrobust.errors import ConfigError
    from quadrobust.experiments.study import check_run_folders

    with pytest.raises(ConfigError, match="would both be written as"):
        check_run_folders([("a.b", "baseline", "bsc"), ("a/b", "baseline", "bsc")])


def test_control_characters_are_escaped_so_the_folder_reads_back(tmp_path, make_scenario):
    scen = make_scenario(name="s", duration=0.2,
                         header='title = "bell\\u0007 nul\\u0000 tab\\t cr\\r del\\u007F"')
    out = tmp_path / "r"
    assert _run(["run", str(scen), "-c", "bsc", "--out", str(out)]).exit_code == 0
    res = _run(["rerun", str(out)])
    assert res.exit_code == 0, res.output
    import tomllib

    title = tomllib.loads((out / "scenario.toml").read_text())["scenario"]["title"]
    assert title == "bell\x07 nul\x00 tab\t cr\r del\x7f"


# --- 5. a resumed job is the job that was started ---------------------------------------------


def _interrupted_mc(tmp_path, out, extra=()):
    from quadrobust.analysis.study_config import Study
    from quadrobust.config import validate
    from quadrobust.experiments.montecarlo import run_montecarlo
    from quadrobust.scenario.config import load_scenario

    calls = [0]

    def stop(done, total, what):
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt

    study = validate(Study, {"vehicle": {"mass": {"relative": 0.1}}}, "test")
    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(load_scenario(*extra or ("scenario2",), duration=0.5), ["bsc"], 6, 4,
                       study, "study", out, chunk=2, progress=stop)


def test_resume_refuses_options_that_disagree(tmp_path):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    job = (partial_folder(out) / "job.json").read_bytes()
    for args, option in ((["--runs", "7"], "--runs"), (["--seed", "5"], "--seed"),
                         (["--controllers", "pidsmc"], "--controllers"),
                         (["--chunk", "3"], "--chunk"), (["scenario1"], "SCENARIO"),
                         (["scenario2"], "SCENARIO"),  # the job flew 0.5 s of it
                         (["--duration", "1"], "--duration"), (["--parquet"], "--parquet")):
        res = _run(["montecarlo", *args, "--resume", str(out)])
        assert res.exit_code == 2 and option in _flat(res) and "disagrees" in _flat(res), args
        assert (partial_folder(out) / "job.json").read_bytes() == job and not out.exists()
    res = _run(["montecarlo", "scenario2", "--duration", "0.5", "--runs", "6", "--seed", "4",
                "--controllers", "bsc", "--chunk", "2", "--threads", "1", "--resume", str(out)])
    assert res.exit_code == 0, res.output  # options that agree, and --threads, are accepted
    assert (out / "nominal.toml").is_file() and (out / "vehicle.toml").is_file()


def test_resume_reads_no_input_again(tmp_path, monkeypatch):
    """A vehicle file named by a relative path and edited after the start does not leak in."""
    from quadrobust.scenario.config import builtin_dir

    monkeypatch.chdir(tmp_path)
    Path("veh.toml").write_text('[vehicle]\nbase = "A"\nmass = 0.5\n')
    Path("s.toml").write_text((builtin_dir() / "scenario2.toml").read_text()
                              .replace('vehicle = "A"', 'vehicle = "veh.toml"'))
    _interrupted_mc(tmp_path, tmp_path / "cut", extra=("s.toml",))
    Path("veh.toml").write_text('[vehicle]\nbase = "A"\nmass = 0.9\n')
    assert _run(["montecarlo", "--resume", "cut"]).exit_code == 0
    Path("veh.toml").write_text('[vehicle]\nbase = "A"\nmass = 0.5\n')
    res = _run(["montecarlo", "s.toml", "--duration", "0.5", "--controllers", "bsc", "--runs",
                "6", "--seed", "4", "--chunk", "3", "--study", str(_study(tmp_path)), "--out",
                "full"])
    assert res.exit_code == 0, res.output
    assert Path("cut/runs.csv").read_text() == Path("full/runs.csv").read_text()
    assert "mass = 0.5" in Path("cut/vehicle.toml").read_text()


def _study(tmp_path: Path) -> Path:
    path = tmp_path / "study.toml"
    path.write_text("[vehicle]\nmass = { relative = 0.1 }\n")
    return path


def test_tampered_chunks_are_refused_with_exit_2(tmp_path):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    chunk = sorted((partial_folder(out) / "chunks").glob("*.json"))[0]
    good = chunk.read_text()
    rows = json.loads(good)
    cases = {
        "not json": "{",
        "not a list": json.dumps({"a": 1}),
        "wrong run id": json.dumps([{**rows[0], "run": 99}, *rows[1:]]),
        "extra column": json.dumps([{**rows[0], "evil": 1}, *rows[1:]]),
        "string metric": json.dumps([{**rows[0], "rmse_pos": "1"}, *rows[1:]]),
        "wrong sampled mass": json.dumps([{**rows[0], "mass": 1.0}, *rows[1:]]),
        "short": json.dumps(rows[:1]),
    }
    for label, text in cases.items():
        chunk.write_text(text)
        res = _run(["montecarlo", "--resume", str(out)])
        assert res.exit_code == 2 and chunk.name in _flat(res), (label, res.output)
        assert not out.exists() and chunk.read_text() == text
    chunk.write_text(good)
    assert _run(["montecarlo", "--resume", str(out)]).exit_code == 0


def test_argument_errors_leave_no_partial_job(tmp_path):
    before = _tree(tmp_path)
    for args in (["montecarlo", "scenario2", "--runs", "0"], ["tune", "openloop", "--scenario",
                 "scenario2"], ["tune", "pidsmc", "--scenario", "scenario2", "--budget", "1"],
                 ["tune", "pidsmc", "--scenario", "scenario2", "--popsize", "1"],
                 ["tune", "pidsmc", "--scenario", "scenario2", "--budget", "5",
                  "--popsize", "6"]):
        res = _run([*args, "--out", str(tmp_path / "o")])
        assert res.exit_code == 2, (args, res.output)
    assert _tree(tmp_path) == before and not list(tmp_path.iterdir())


# --- 8. bad command-line values, faults and signals --------------------------------------------

BAD_ARGS = [
    (["montecarlo", "scenario2", "--seed", "-1"], "--seed"),
    (["montecarlo", "scenario2", "--seed", str(2**64)], "--seed"),
    (["tune", "pidsmc", "--scenario", "scenario2", "--seed", "-3"], "--seed"),
    (["montecarlo", "scenario2", "--threads", "100000"], "--threads"),
    (["sweep", "scenario2", "--param", "mass=0.3:0.5:3", "--threads", "0"], "--threads"),
    (["montecarlo", "scenario2", "--chunk", "0"], "--chunk"),
    (["run", "scenario2", "-c", "bsc", "--log-every", str(10**20)], "--log-every"),
    (["run", "scenario2", "-c", "bsc", "--log-every", "30000"], "--log-every"),
    (["run", "scenario2", "-c", "bsc", "--duration", "nan"], "--duration"),
    (["run", "scenario2", "-c", "bsc", "--duration", "inf"], "--duration"),
    (["run", "scenario2", "-c", "bsc", "--format", "csv,csv"], "--format"),
    (["tune", "pidsmc", "--scenario", "scenario2", "--popsize", "1"], "--popsize"),
    (["tune", "pidsmc", "--scenario", "scenario2", "--budget", "1"], "--budget"),
    (["tune", "openloop", "--scenario", "scenario2"], "no gains to tune"),
    (["tune", "pidsmc", "--scenario", "scenario2", "--plants", "0"], "--plants"),
    (["sweep", "scenario2", "--param", "gains.K_P=-1:1:3", "--controllers", "pidsmc"],
     "--param gains.K_P"),
    (["sweep", "scenario2", "--param", "gains.phi.zeta=0:1:3", "--controllers", "pidsmc"],
     "--param gains.phi.zeta"),
    (["sweep", "scenario2", "--param", "mass=0.3:0.5:100000000000000000000"], "--param"),
    (["sweep", "scenario2", "--param", "mass=0.3:0.5:3", "--param", "mass=0.1:0.2:2"],
     "given twice"),
    (["sweep", "scenario2", "--param", "Jr=-1e-3:1e-3:3"], "must not be negative"),
    (["sweep", "scenario2", "--param", "k_dx=-1:1:3"], "must not be negative"),
    (["sweep", "scenario2", "--param", "disturbance_scale=-1:1:3"], "must not be negative"),
    (["sweep", "scenario2", "--param", "x0_phi=0:2:3"], "pi/2"),
    (["compare", "scenario2", "--controllers", "bsc,bsc"], "named twice"),
]


@pytest.mark.parametrize("args, fragment", BAD_ARGS, ids=[" ".join(a[:4]) for a, _ in BAD_ARGS])
def test_bad_command_line_values(tmp_path, args, fragment):
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "o")])
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code == 2, res.output
    assert fragment in _flat(res), res.output
    assert list(tmp_path.iterdir()) == []


def test_a_write_fault_exits_74_and_publishes_nothing(tmp_path, monkeypatch):
    import errno

    from quadrobust.io import writers

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", "timeseries.csv")

    monkeypatch.setattr(writers, "write_csv", full)
    res = runner.invoke(app, ["run", *QUICK, "--out", str(tmp_path / "o")])
    assert res.exit_code == 74 and "No space left on device" in _flat(res), res.output
    assert "nothing was published" in _flat(res) and list(tmp_path.iterdir()) == []


def test_a_write_fault_in_a_study_keeps_its_finished_chunks(tmp_path, monkeypatch):
    import errno

    from quadrobust.experiments import montecarlo

    def full(*a, **k):
        raise OSError(errno.EACCES, "Permission denied", "runs.csv")

    monkeypatch.setattr(montecarlo, "write_rows", full)
    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--controllers", "bsc", "--runs", "4",
                              "--duration", "0.2", "--chunk", "2", "--study",
                              str(_study(tmp_path)), "--out", str(out)])
    assert res.exit_code == 74 and "Permission denied" in _flat(res), res.output
    assert "finished chunks are kept" in _flat(res)
    assert not out.exists() and len(list((partial_folder(out) / "chunks").glob("*.json"))) == 2
    monkeypatch.undo()
    assert _run(["montecarlo", "--resume", str(out)]).exit_code == 0


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signals_on_run_clean_up_and_exit_with_the_documented_code(tmp_path, sig, code):
    out = tmp_path / "r"
    # 400 s of logs in three formats: seconds of writing, for the signal to land in
    # SIGINT at its default in the child: a shell that runs the suite in the background starts it
    # with SIGINT ignored, and Python then installs no KeyboardInterrupt handler
    proc = subprocess.Popen(_cli("run", "scenario2", "-c", "bsc", "--duration", "400", "--format",
                                 "csv,netcdf,mat", "--out", str(out)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.name.startswith(".r.partial-") for p in tmp_path.iterdir()):
            break
        time.sleep(0.005)
    assert proc.poll() is None, "the run finished before the test could stop it"
    os.kill(proc.pid, sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "nothing was written" in stderr
    assert list(tmp_path.iterdir()) == []  # no partial folder, no lock file, no output


# --- found by the hostile review of this round ---------------------------------------------


def test_a_user_file_at_the_lock_name_is_kept_and_refused(tmp_path):
    lock = tmp_path / ".r.lock"
    lock.write_text("my own notes")
    res = _run(["run", *QUICK, "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and "in the way of the output's lock" in _flat(res)
    assert lock.read_text() == "my own notes" and not (tmp_path / "r").exists()


def test_an_empty_folder_of_the_user_blocks_overwrite(tmp_path):
    out = tmp_path / "r"
    assert _run(["run", *QUICK, "--out", str(out)]).exit_code == 0
    (out / "mysub").mkdir()
    res = _run(["run", *QUICK, "--out", str(out), "--overwrite"])
    assert res.exit_code == 2 and "mysub/" in _flat(res) and (out / "mysub").is_dir()


def test_a_vehicle_file_named_in_the_scenario_is_an_input(tmp_path):
    from quadrobust.scenario.config import builtin_dir

    out = tmp_path / "r"
    assert _run(["run", *QUICK, "--out", str(out)]).exit_code == 0
    scen = tmp_path / "s.toml"
    scen.write_text((builtin_dir() / "scenario2.toml").read_text()
                    .replace('vehicle = "A"', f'vehicle = "{out / "vehicle.toml"}"'))
    res = _run(["run", str(scen), "-c", "bsc", "--duration", "0.2", "--out", str(out),
                "--overwrite"])
    assert res.exit_code == 2 and "holds an input" in _flat(res)


def test_a_target_that_changes_during_an_overwrite_keeps_the_result(tmp_path):
    from quadrobust.errors import PublishError
    from quadrobust.experiments.reproduce import run_compare

    out = tmp_path / "cmp"
    run_compare("scenario2", ["bsc"], out, {}, None, 0.2, with_figures=False)

    def meddle(done, total, what):
        if done == 0:
            (out / "mine.txt").write_text("mine")

    with pytest.raises(PublishError) as info:
        run_compare("scenario2", ["bsc"], out, {}, None, 0.2, overwrite=True, progress=meddle,
                    with_figures=False)
    kept = Path(str(info.value).split("kept at ")[1].split(";")[0].strip())
    assert (kept / "COMPLETE").is_file() and (out / "mine.txt").read_text() == "mine"


def test_an_edited_input_of_a_partial_job_is_refused(tmp_path):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    saved = partial_folder(out) / "scenario.toml"
    saved.write_text(saved.read_text().replace("duration = 0.5", "duration = 0.6"))
    res = _run(["montecarlo", "--resume", str(out)])
    assert res.exit_code == 2 and "scenario.toml" in _flat(res) and "changed" in _flat(res)
    job = partial_folder(out) / "job.json"
    data = json.loads(job.read_text())
    del data["inputs"]
    job.write_text(json.dumps(data))
    res = _run(["montecarlo", "--resume", str(out)])
    assert res.exit_code == 2 and "records no inputs" in _flat(res)


def test_resume_needs_the_same_plugin_code(tmp_path, isolated_registry):
    plugin = hover_plugin(tmp_path / "hover.py")
    _interrupted_plugin_mc(tmp_path / "cut", plugin)
    hover_plugin(plugin, kp="9.0")
    res = _run(["montecarlo", "--resume", str(tmp_path / "cut"), "--plugin", str(plugin)])
    assert res.exit_code == 2 and "--plugin" in _flat(res) and "same" in _flat(res)
    hover_plugin(plugin)  # the same code again: the job goes on
    res = _run(["montecarlo", "--resume", str(tmp_path / "cut"), "--plugin", str(plugin)])
    assert res.exit_code == 0, res.output


def _interrupted_plugin_mc(out: Path, plugin: Path) -> None:
    from quadrobust.analysis.study_config import Study
    from quadrobust.config import validate
    from quadrobust.control.contract import load_plugin
    from quadrobust.experiments.montecarlo import run_montecarlo
    from quadrobust.scenario.config import load_scenario

    load_plugin(str(plugin))

    def stop(done, total, what):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(load_scenario("scenario2", duration=0.2), ["hover"], 4, 0,
                       validate(Study, {"vehicle": {"mass": {"relative": 0.1}}}, "test"),
                       "study", out, chunk=2, progress=stop, plugins=(str(plugin),))


@pytest.mark.parametrize("field, value", [("chunk", -1), ("chunk", 0), ("seed", -1),
                                          ("seed", 2**200), ("controllers", []),
                                          ("controllers", ["bsc", "bsc"]), ("runs", 0)])
def test_job_values_a_new_job_would_refuse_are_refused_on_resume(tmp_path, field, value):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    from quadrobust.io.resumable import _seal

    job = partial_folder(out) / "job.json"
    data = {**json.loads(job.read_text()), field: value}
    job.write_text(json.dumps(data))
    res = runner.invoke(app, ["montecarlo", "--resume", str(out)])
    assert res.exit_code == 2 and "seal" in _flat(res)  # an edited job.json is noticed
    job.write_text(json.dumps({**data, "sealed": _seal(data)}))  # and resealed, it is checked
    res = runner.invoke(app, ["montecarlo", "--resume", str(out)])
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code == 2 and "job.json" in _flat(res), res.output
    assert not out.exists()


@pytest.mark.parametrize("label, change", [
    ("bool run id", {"run": False}), ("huge int metric", {"rmse_pos": 10**400}),
    ("odd status", {"status": "fine\x1b[2J"}), ("long status", {"status": "x" * 5000}),
    ("int t_stop", {"t_stop": 1})])
def test_chunk_rows_are_checked_cell_by_cell(tmp_path, label, change):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    chunk = sorted((partial_folder(out) / "chunks").glob("*.json"))[0]
    rows = json.loads(chunk.read_text())
    chunk.write_text(json.dumps([{**rows[0], **change}, *rows[1:]]))
    res = runner.invoke(app, ["montecarlo", "--resume", str(out)])
    assert res.exit_code == 2 and chunk.name in _flat(res), (label, res.output)


def test_a_grid_too_large_is_refused_before_it_is_built(tmp_path):
    t0 = time.monotonic()
    res = _run(["sweep", "scenario2", "--param", "mass=0.5:1.5:100000", "--param",
                "disturbance_scale=0:1:100000", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "grid points" in _flat(res)
    assert time.monotonic() - t0 < 5 and list(tmp_path.iterdir()) == []


def test_a_name_too_long_for_the_file_system_is_refused_up_front(tmp_path):
    # --runs 1: the one-run study a study file need not vary (tmp_path stays empty)
    for cmd in (["run", *QUICK], ["montecarlo", "scenario2", "--runs", "1"]):
        res = _run([*cmd, "--out", str(tmp_path / ("n" * 250))])
        assert res.exit_code == 2 and "bytes long" in _flat(res), res.output
    assert list(tmp_path.iterdir()) == []


def test_late_bad_input_leaves_no_created_folders(tmp_path):
    for extra in (["-c", "nosuch"], ["-c", "bsc", "--gains", str(tmp_path / "none.toml")]):
        res = _run(["run", "scenario2", *extra, "--out", str(tmp_path / "a" / "b" / "c")])
        assert res.exit_code == 2, res.output
    assert list(tmp_path.iterdir()) == []


def test_names_are_printed_with_control_characters_escaped(tmp_path, make_scenario):
    scen = make_scenario(name="s", duration=0.2)
    scen.write_text(scen.read_text().replace('name = "s"', 'name = "evil\\u001b[2J\\u2028x"'))
    res = _run(["run", str(scen), "-c", "bsc", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "\x1b" not in res.output and "\u2028" not in res.output
    assert "\\x1b[2J" in res.output


# --- found by the second hostile review ----------------------------------------------------


def test_overwrite_never_removes_a_partial_folder_quadrobust_did_not_write(tmp_path):
    part = tmp_path / ".o.partial"
    part.mkdir()
    (part / "precious.txt").write_text("mine")
    study = str(_study(tmp_path))
    res = _run(["montecarlo", "scenario2", "--controllers", "bsc", "--runs", "2", "--duration",
                "0.1", "--study", study, "--out", str(tmp_path / "o"), "--overwrite"])
    assert res.exit_code == 2 and "not replaced" in _flat(res)
    assert (part / "precious.txt").read_text() == "mine"
    out = tmp_path / "mc"  # a real partial job with a file of the user's in it
    _interrupted_mc(tmp_path, out)
    (partial_folder(out) / "notes.txt").write_text("mine")
    res = _run(["montecarlo", "scenario2", "--study", study, "--out", str(out), "--overwrite"])
    assert res.exit_code == 2 and "notes.txt" in _flat(res)
    assert (partial_folder(out) / "notes.txt").is_file()


def test_an_edited_job_record_is_refused(tmp_path):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    job = partial_folder(out) / "job.json"
    data = json.loads(job.read_text())
    data["study"]["failure"]["max_rmse_pos"] = 99.0
    job.write_text(json.dumps(data))
    res = _run(["montecarlo", "--resume", str(out)])
    assert res.exit_code == 2 and "seal" in _flat(res)


def _run_folder(tmp_path, fmt="csv") -> Path:
    out = tmp_path / f"r-{fmt.replace(',', '-')}"
    assert _run(["run", *QUICK, "--format", fmt, "--out", str(out)]).exit_code == 0
    return out


def test_rerun_never_says_identical_for_these_folders(tmp_path):
    # no manifest: whether files were removed cannot be told
    out = _run_folder(tmp_path)
    (out / "MANIFEST.json").unlink()
    res = _run(["rerun", str(out)])
    assert res.exit_code == 3 and "MANIFEST.json" in _flat(res)
    # a renamed column is a difference, not a traceback
    out = _run_folder(tmp_path / "b")
    lines = (out / "timeseries.csv").read_text().splitlines()
    lines[0] = lines[0].replace(",x,", ",xx,", 1)
    (out / "timeseries.csv").write_text("\n".join(lines) + "\n")
    res = runner.invoke(app, ["rerun", str(out)])
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code == 1 and "timeseries.csv" in _flat(res)


def test_rerun_refuses_complex_mat_signals_and_netcdf_without_its_status(tmp_path):
    import xarray as xr
    from scipy.io import loadmat, savemat

    out = _run_folder(tmp_path, "mat")
    m = loadmat(out / "timeseries.mat", simplify_cells=True)
    m["signals"]["x"] = m["signals"]["x"] + 1j
    savemat(out / "timeseries.mat", {k: v for k, v in m.items() if not k.startswith("__")})
    assert _run(["rerun", str(out)]).exit_code != 0
    out = _run_folder(tmp_path, "netcdf")
    with xr.open_dataset(out / "timeseries.nc") as ds:
        ds = ds.load()
    del ds.attrs["run"]
    ds.to_netcdf(out / "timeseries.nc")
    res = _run(["rerun", str(out)])
    assert res.exit_code != 0 and "timeseries.nc" in _flat(res)


def test_rerun_does_not_block_on_a_fifo(tmp_path):
    out = _run_folder(tmp_path)
    (out / "metrics.json").unlink()
    os.mkfifo(out / "metrics.json")
    t0 = time.monotonic()
    res = _run(["rerun", str(out)])
    assert res.exit_code in (1, 3) and "metrics.json" in _flat(res)
    assert time.monotonic() - t0 < 60


def test_a_symlinked_partial_job_is_not_resumed(tmp_path):
    out = tmp_path / "mc"
    _interrupted_mc(tmp_path, out)
    moved = tmp_path / "moved"
    partial_folder(out).rename(moved)
    partial_folder(out).symlink_to(moved)
    res = _run(["montecarlo", "--resume", str(out)])
    assert res.exit_code == 2 and "symbolic link" in _flat(res)
    assert (moved / "job.json").is_file() and not out.exists()
