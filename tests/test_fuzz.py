"""Hostile input: every input either loads or is refused with a ConfigError, never a traceback."""

from __future__ import annotations

import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadrobust.analysis.study_config import load_study
from quadrobust.analysis.tuning import load_objective
from quadrobust.control.contract import get_controller
from quadrobust.errors import ConfigError, ExpressionError
from quadrobust.io import tomlw
from quadrobust.model.vehicle import load_vehicle
from quadrobust.scenario import expr as ex
from quadrobust.scenario.config import builtin_dir, load_scenario

FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
ALPHABET = "t0123456789.+-*/() episncoxqrtahgbl_,[]{}'\"=:\\"

scalars = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                    st.booleans(), st.text(max_size=30))
keys = st.sampled_from(["scenario", "name", "simulation", "duration", "control_period",
                        "substeps", "reference", "x", "y", "z", "psi", "phi", "disturbance",
                        "until", "expr", "vehicle", "mass", "gains", "c1", "K", "zeta",
                        "initial_state", "controller", "options", "cascade", "study", "spread",
                        "relative", "bogus"])
tables = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=5)), max_leaves=25)
documents = st.dictionaries(keys, tables, max_size=6)


@FUZZ
@given(st.text(alphabet=ALPHABET, max_size=80))
def test_expression_parser_never_crashes(text):
    try:
        node = ex.parse(text)
    except ExpressionError:
        return
    import numpy as np

    t = np.linspace(0, 3, 7)
    ex.evaluate(node, t)
    ex.evaluate(ex.diff(ex.diff(node)), t)


def _write(tmp_path, doc) -> str:
    try:
        text = tomlw.dumps(doc)
        tomllib.loads(text)
    except (TypeError, tomllib.TOMLDecodeError, ValueError):
        text = repr(doc)  # not valid TOML: the loader must say so
    path = tmp_path / "f.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@FUZZ
@given(documents)
def test_scenario_loader_on_random_documents(tmp_path, doc):
    path = _write(tmp_path, doc)
    try:
        load_scenario(path)
    except ConfigError:
        pass


def _mutations():
    base = tomllib.loads((builtin_dir() / "scenario1.toml").read_text())
    paths = [("simulation", "duration"), ("simulation", "substeps"), ("initial_state", "psi"),
             ("disturbance", "beyond"), ("scenario", "vehicle"), ("reference", "x")]
    return base, paths


@FUZZ
@given(st.integers(0, 5), tables)
def test_scenario_loader_on_mutated_builtin(tmp_path, which, value):
    base, paths = _mutations()
    table, key = paths[which]
    base[table][key] = value
    path = _write(tmp_path, base)
    try:
        load_scenario(path)
    except ConfigError:
        pass


@FUZZ
@given(documents)
def test_vehicle_gains_study_objective_loaders(tmp_path, doc):
    path = _write(tmp_path, doc)
    for load in (lambda p: load_vehicle(p, source=p), get_controller("pidsmc").load_gains,
                 get_controller("smc").load_gains, load_study, load_objective):
        try:
            load(path)
        except ConfigError:
            pass


@pytest.mark.parametrize("junk", [b"\x00\xff\xfe", "é".encode("latin-1"), b"[a\n" * 1000])
def test_binary_and_broken_files(tmp_path, junk):
    path = tmp_path / "junk.toml"
    path.write_bytes(junk)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert "junk.toml" in str(info.value)
