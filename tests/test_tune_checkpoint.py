"""The CMA-ES checkpoint of an interrupted tuning is plain, validated JSON: nothing read from a
partial folder is unpickled or executed, a tampered checkpoint is refused with exit 2 and the
partial folder kept, and a resumed run equals an uninterrupted one bit for bit."""

from __future__ import annotations

import json
import pickle
import shutil

import pytest
from typer.testing import CliRunner

from quadrobust.analysis.study_config import Study
from quadrobust.analysis.tuning import CHECKPOINT_NAME, Objective
from quadrobust.cli import app
from quadrobust.experiments.tune import run_tune
from quadrobust.io.resumable import partial_folder
from quadrobust.scenario.config import load_scenario

runner = CliRunner()


def _stop_after(n_calls):
    calls = [0]

    def progress(done, total, what):
        calls[0] += 1
        if calls[0] == n_calls:
            raise KeyboardInterrupt

    return progress


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """An uninterrupted tuning and the partial folder of the same tuning cut after 2 of its
    4 generations (budget 40, population 12), made once for the module."""
    base = tmp_path_factory.mktemp("tune")
    args = ("pidsmc", [load_scenario("scenario2", duration=2.0)], Objective(), 40, 2, Study(), 1)
    run_tune(*args, base / "full")
    with pytest.raises(KeyboardInterrupt):
        run_tune(*args, base / "cut", progress=_stop_after(2))
    assert (partial_folder(base / "cut") / "chunks" / CHECKPOINT_NAME).is_file()
    return base


@pytest.fixture
def cut(made, tmp_path):
    """A fresh copy of the interrupted job: returns its output folder (not yet there)."""
    out = tmp_path / "cut"
    shutil.copytree(partial_folder(made / "cut"), partial_folder(out))
    return out


class _Payload:
    """Unpickling this creates (opens for writing) the marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _payload(marker) -> bytes:
    return pickle.dumps(_Payload(marker))


def _checkpoint(out):
    return partial_folder(out) / "chunks" / CHECKPOINT_NAME


def _resume(out):
    return runner.invoke(app, ["tune", "--resume", str(out)])


def _same_as_full(made, out):
    for name in ("tuned_gains.toml", "history.csv"):
        assert (out / name).read_text() == (made / "full" / name).read_text(), name


def test_the_payload_would_run_if_unpickled(tmp_path):
    control = tmp_path / "control"
    pickle.loads(_payload(control))  # the check below would mean nothing otherwise
    assert control.exists()


def test_a_pickle_left_in_the_partial_folder_is_never_opened(made, cut, tmp_path):
    marker = tmp_path / "pwned"
    (partial_folder(cut) / "chunks" / "cma_state.pkl").write_bytes(_payload(marker))
    res = _resume(cut)
    assert res.exit_code == 0, res.output
    assert not marker.exists()
    _same_as_full(made, cut)  # the pickle is ignored, the JSON checkpoint is used


def test_pickle_bytes_in_place_of_the_checkpoint_are_refused(cut, tmp_path):
    marker = tmp_path / "pwned"
    _checkpoint(cut).write_bytes(_payload(marker))
    res = _resume(cut)
    flat = "".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert not marker.exists()
    assert "".join(str(_checkpoint(cut)).split()) in flat and "Traceback" not in res.output
    assert _checkpoint(cut).is_file() and not cut.exists()


def test_resume_equals_the_uninterrupted_run_bit_for_bit(made, cut):
    data = json.loads(_checkpoint(cut).read_text())
    assert data["evaluations"] == 24 and [len(g["x"]) for g in data["generations"]] == [12, 12]
    res = _resume(cut)
    assert res.exit_code == 0, res.output
    _same_as_full(made, cut)
    assert not partial_folder(cut).exists()


def _edit_x(d):
    d["generations"][1]["x"][3][5] += 1e-12  # passes the schema; the replay finds it


def _edit_f(d):
    f = d["generations"][0]["f"]  # another ranking: generation 2 is not what cma asks for
    f.reverse()


def _scale_f(d):
    d["generations"][0]["f"] = [v * 0.01 for v in d["generations"][0]["f"]]  # same ranking


def _last_f(d):
    d["generations"][-1]["f"][0] = 1e-4  # the last generation steers nothing on replay


def _wrong_dimension(d):
    d["generations"][0]["x"][0].append(0.0)


def _not_a_list(d):
    d["generations"] = {"x": 1}


def _nan(d):
    d["generations"][1]["f"][0] = float("nan")


def _too_many(d):
    d["generations"].append(d["generations"][0])
    d["generations"].append(d["generations"][0])
    d["evaluations"] = 48


def _count(d):
    d["evaluations"] = 12


def _other_seed(d):
    d["cma_seed"] += 1


def _boolean(d):
    d["generations"][0]["x"][0][0] = True


@pytest.mark.parametrize("edit", [_edit_x, _edit_f, _scale_f, _last_f, _wrong_dimension, _not_a_list, _nan,
                                  _too_many, _count, _other_seed, _boolean, "truncated",
                                  "not json", "deep"])
def test_a_tampered_checkpoint_exits_2_and_keeps_the_partial_folder(cut, edit):
    path = _checkpoint(cut)
    text = path.read_text()
    if edit == "truncated":
        text = text[: len(text) // 2]
    elif edit == "not json":
        text = "[1, 2, 3]"
    elif edit == "deep":
        text = "[" * 40000 + "]" * 40000  # under the size limit, over the recursion limit
    else:
        data = json.loads(text)
        edit(data)
        text = json.dumps(data)  # writes NaN as NaN
    path.write_text(text)
    res = _resume(cut)
    flat = "".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "".join(str(path).split()) in flat and "Traceback" not in res.output
    assert path.read_text() == text and (partial_folder(cut) / "job.json").is_file()
    assert not cut.exists()


def test_cmaes_resumed_after_any_generation_equals_the_uninterrupted_run(tmp_path):
    """On a cheap objective that also draws from NumPy's global generator (which cma samples
    from): a cut after every generation, the truncated last one included, replays exactly."""
    import numpy as np

    from quadrobust.analysis.tuning import cmaes

    def f(pop):
        np.random.rand(3)  # must not shift cma's samples, or a replay could not match
        return np.sum((pop - 0.3) ** 2, axis=1)

    box = (np.zeros(3), np.full(3, -2.0), np.full(3, 2.0))
    full = cmaes(f, *box, budget=45, seed=4, popsize=6)
    assert full.evaluations == 45 and len(full.history) == 8  # 7 x 6 + 3
    for cut_after in range(1, 9):
        ck = tmp_path / f"c{cut_after}" / CHECKPOINT_NAME
        ck.parent.mkdir()
        with pytest.raises(KeyboardInterrupt):
            cmaes(f, *box, budget=45, seed=4, popsize=6, checkpoint=ck,
                  progress=_stop_after(cut_after))
        again = cmaes(f, *box, budget=45, seed=4, popsize=6, checkpoint=ck)
        assert again.history == full.history and again.best_f == full.best_f
        assert again.best_x.tobytes() == full.best_x.tobytes()
