"""No valid input hangs or explodes; every bad input gets a message and exit 2.

One test per mechanism: integer literals beyond float range, the cost of derivatives (shared
subexpressions, the MAX_DERIVED_NODES cap), many pieces, the scenario work cap, the step count
of the grid, unreadable or hostile TOML files, and truncated normals drawn by inverse CDF.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.analysis.study_config import Study, sample_runs, truncated_normal
from quadrobust.cli import app
from quadrobust.config import MAX_TOML_DEPTH, parse_toml, read_toml
from quadrobust.errors import ConfigError, ExpressionError
from quadrobust.model.vehicle import load_vehicle
from quadrobust.scenario import compile as C
from quadrobust.scenario import expr as ex
from quadrobust.scenario.config import builtin_dir, load_scenario

runner = CliRunner()
SCEN1 = (builtin_dir() / "scenario1.toml").read_text()
NESTED_SIN = "sin(" * 100 + "t" + ")" * 100


def _cli_refuses(tmp_path: Path, path: Path, *fragments: str) -> str:
    """`quadrobust run` on `path` exits 2 with every fragment in its message and writes nothing."""
    before = sorted(p.name for p in tmp_path.iterdir())
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(path), "-c", "bsc", "--out", str(out)],
                        catch_exceptions=False)
    msg = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    for frag in fragments:
        assert frag in msg, (frag, msg)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no partial files
    return msg


def _reference(x: str) -> str:
    return f'x = "{x}"\ny = "2"\nz = "3"\npsi = "0.3"'


# --- 1. expressions: literals beyond float range, shared derivatives, the derivative cap ------

def _pow_chains(chains: int, levels: int) -> str:
    """Sums of (((k.5*t)**t)**t)...: the fastest-growing derivatives the parse caps admit."""
    terms = []
    for k in range(chains):
        s = f"{k + 1}.5*t"
        for _ in range(levels):
            s = f"({s})**t"
        terms.append(s)
    return "+".join(terms)


@contextlib.contextmanager
def _counted(module, name):
    """The calls of module.name made inside the block, each as its argument tuple."""
    calls = []
    real = getattr(module, name)

    def counting(*args):
        calls.append(args)
        return real(*args)

    setattr(module, name, counting)
    try:
        yield calls
    finally:
        setattr(module, name, real)


def test_expression_cost_is_bounded(tmp_path, make_scenario):
    # an integer literal without a float is an ExpressionError, and a message through the CLI
    with pytest.raises(ExpressionError, match="beyond the floating-point range"):
        ex.parse("1" + "0" * 400 + "*t")
    path = make_scenario(reference=_reference("1" + "0" * 400 + "*t"))
    _cli_refuses(tmp_path, path, "hover.toml", "reference.x", "beyond the floating-point range")

    # shared subexpressions: the nested sin (100 deep) and its two derivatives are a DAG of a
    # few hundred distinct nodes (a tree of 2^100), compiled on 80,001 samples in well under 1 s
    node = ex.parse(NESTED_SIN)
    d1 = ex.diff(node)
    d2 = ex.diff(d1)
    assert ex.size(d2) < 1000 and ex.size(node, d1, d2) < 1000
    path = make_scenario(duration=80.0, reference=_reference(NESTED_SIN))
    with _counted(ex, "_eval_block") as blocks:
        comp = C.compile_scenario(load_scenario(str(path)))
    # bounded work, counted rather than timed: each block of samples evaluates the shared DAG
    # (under 1,000 distinct parts, not the 2^100 of its tree), and each sample of each signal,
    # derivative and stage time once (34 x 80,001 samples measured: 34 signals)
    assert max(len(order) for order, _, _ in blocks) < 1000
    assert sum(t.size for _, _, t in blocks) <= 40 * comp.t.size
    # exact values: r = sin^100(t), r' = prod cos(sin^k(t)), r'' by the chain rule
    t = comp.t[[0, 12345, 80000]]
    f = [t]
    for _ in range(100):
        f.append(np.sin(f[-1]))
    dr = np.prod([np.cos(f[k]) for k in range(100)], axis=0)
    ddr = dr * sum(-np.sin(f[k]) / np.cos(f[k]) * np.prod([np.cos(f[j]) for j in range(k)],
                                                          axis=0) for k in range(100))
    np.testing.assert_array_equal(comp.reference[[0, 12345, 80000], 0], f[-1])
    np.testing.assert_allclose(comp.reference[[0, 12345, 80000], 4], dr, rtol=1e-12)
    np.testing.assert_allclose(comp.reference[[0, 12345, 80000], 8], ddr, rtol=1e-9, atol=1e-15)

    # sharing and blocking change no value: several roots at once, or in slices, bit for bit
    tt = np.random.default_rng(0).uniform(-3, 90, 3 * ex.EVAL_CHUNK + 17)
    together = ex.evaluate_all([node, d1, d2], tt)
    for n, v in zip((node, d1, d2), together, strict=True):
        assert v.tobytes() == ex.evaluate(n, tt).tobytes()
        parts = np.concatenate([ex.evaluate(n, tt[i:i + 1000]) for i in range(0, tt.size, 1000)])
        assert parts.tobytes() == v.tobytes()

    # one chain of powers 95 deep passes; three chains exceed the cap: refused, and quickly
    assert ex.size(ex.diff(ex.diff(ex.parse(_pow_chains(1, 95))))) <= ex.MAX_DERIVED_NODES
    big = _pow_chains(3, 40)
    with _counted(ex, "_diff_rule") as rules, \
            pytest.raises(ExpressionError, match="derivative of this expression is too large"):
        ex.diff(ex.diff(ex.parse(big)))
    # refused quickly: each distinct part differentiated once per derivative (129 + 729 parts
    # measured), never the derivative's tree
    assert len(rules) <= 2 * ex.MAX_DERIVED_NODES
    path = make_scenario(reference=_reference(big))
    _cli_refuses(tmp_path, path, "hover.toml", "reference.x[0].expr",
                 "derivative of this expression is too large", "simplify it")
    # a disturbance is not differentiated: the same expression is fine there
    path = make_scenario(name="dist", duration=1.0, disturbance=f'x = "{big}"')
    C.compile_scenario(load_scenario(str(path)))


# --- 2. compile: pieces grouped by time, the total work cap ------------------------------------

def _mask_reference(pieces, t_eval, t_select, dt, order):
    """The former algorithm: one boolean mask per piece."""
    idx = C.piece_index(pieces, t_select, dt)
    out = np.zeros(t_eval.shape)
    for i, p in enumerate(pieces):
        mask = idx == i
        if mask.any():
            node = p.node
            for _ in range(order):
                node = ex.diff(node)
            out[mask] = ex.evaluate(node, t_eval[mask])
    return out


def test_compile_groups_pieces_and_caps_work(tmp_path, make_scenario):
    n = 2500
    rows = ",".join(f'{{until={80 * (i + 1) / n:.4f},expr="{i % 7}*sin(t)+{i % 3}*t"}}'
                    for i in range(n - 1))
    pieces_toml = f'[{rows}, {{ expr = "0.5" }}]'
    path = make_scenario(duration=80.0,
                          reference=f'x = {pieces_toml}\ny = "2"\nz = "3"\npsi = "0.3"',
                          disturbance=f"y = {pieces_toml}")
    loaded = load_scenario(str(path))
    t0 = time.perf_counter()
    comp = C.compile_scenario(loaded)
    assert time.perf_counter() - t0 < 5.0  # the mask per piece took ~pieces x samples
    pieces = loaded.config.reference.x
    for order in range(3):
        want = _mask_reference(pieces, comp.t, comp.t, 1e-3, order)
        assert comp.reference[:, 4 * order].tobytes() == want.tobytes()
    stage_t = comp.t[:-1, None] + 1e-3 * comp.tableau.c[None, :]
    stage_sel = np.repeat(comp.t[:-1, None], comp.tableau.c.size, axis=1)
    want = _mask_reference(loaded.config.disturbance.y, stage_t, stage_sel, 1e-3, 0)
    assert comp.disturbance_stages[:, :, 1].tobytes() == want.tobytes()
    # times in no order (2-D, shuffled) are grouped by a stable sort: the same values
    rng = np.random.default_rng(1)
    te = rng.uniform(-1, 85, (400, 3))
    ts = rng.uniform(-1, 85, (400, 3))
    for order in range(3):
        got = C.evaluate_pieces(pieces[:50], te, ts, 1e-3, order)
        assert got.tobytes() == _mask_reference(pieces[:50], te, ts, 1e-3, order).tobytes()

    # the work cap: 4e7 steps pass the step cap, but 4e7 samples x ~800 distinct parts of the
    # nested sin and its derivatives exceed MAX_EXPRESSION_WORK: refused before allocating
    path = make_scenario(name="long", duration=40000.0,
                          reference=_reference(NESTED_SIN))
    with _counted(ex, "_eval_block") as blocks, pytest.raises(ConfigError) as info:
        C.compile_scenario(load_scenario(str(path)))
    assert blocks == []  # refused before any sample was evaluated (or memory allocated)
    err = info.value
    assert err.key == "simulation" and "long.toml" in str(err)
    assert "node-samples" in str(err) and "reference.x" in str(err)
    assert "reduce simulation.duration" in str(err)
    assert f"{C.MAX_EXPRESSION_WORK:.0e}" in str(err)
    _cli_refuses(tmp_path, path, "long.toml", "node-samples", "reduce simulation.duration")


# --- 3. the grid: the number of steps must be finite and at least one --------------------------

@pytest.mark.parametrize("simulation, fragment", [
    ("duration = 1e300\ncontrol_period = 1e-10", "not finite"),
    ("duration = 80.0\ncontrol_period = 5e-324", "not finite"),
    ("duration = 1.7e308\ncontrol_period = 1e-300", "not finite"),
    ("duration = 1e-300", "shorter than one control period"),
    ("duration = 80.0\ncontrol_period = 1e-9", "integration steps"),
])
def test_grid_step_count_is_checked(tmp_path, simulation, fragment):
    text = SCEN1.replace("duration = 80.0          # s; all references are defined to 80 s "
                         "(spec §4)\ncontrol_period = 0.001", simulation)
    assert text != SCEN1
    path = tmp_path / "grid.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == "simulation" and fragment in str(info.value)
    _cli_refuses(tmp_path, path, "grid.toml", "key 'simulation'", fragment)


# --- 4. TOML files: what is not a readable, plain, shallow UTF-8 file is refused -------------

def test_bad_files_are_refused_with_the_reason(tmp_path, monkeypatch):
    (tmp_path / "dir.toml").mkdir()
    os.symlink(tmp_path / "nowhere.toml", tmp_path / "link.toml")
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + SCEN1.encode())
    (tmp_path / "arrays.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    (tmp_path / "inline.toml").write_text("a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n")
    (tmp_path / "dotted.toml").write_text("[" + ".".join(["a"] * 3000) + "]\nb = 1\n")
    (tmp_path / "moderate.toml").write_text("a = " + "[" * 200 + "]" * 200 + "\n")
    (tmp_path / "digits.toml").write_text("a = 1" + "0" * 5000 + "\n")
    (tmp_path / "huge.toml").write_text(SCEN1.replace("duration = 80.0", "duration = 1" + "0" * 400))
    os.mkfifo(tmp_path / "fifo.toml")  # reading it would block: refused before opening
    cases = {
        "dir.toml": "is a directory (expected a TOML file)",
        "link.toml": f"is a symbolic link to {tmp_path / 'nowhere.toml'}, which does not exist",
        "bom.toml": "byte-order mark (BOM)",
        "arrays.toml": "nested too deeply",
        "inline.toml": "nested too deeply",
        "dotted.toml": f"nested more than {MAX_TOML_DEPTH} levels deep",
        "moderate.toml": f"nested more than {MAX_TOML_DEPTH} levels deep",
        "digits.toml": "too many digits",
        "fifo.toml": "is not a regular file",
        "missing.toml": "file not found",
    }
    for name, reason in cases.items():
        with pytest.raises(ConfigError) as info:
            read_toml(tmp_path / name)
        assert str(info.value).startswith(str(tmp_path / name)) and reason in str(info.value)
    assert "save the file as UTF-8 without BOM" in str(pytest.raises(
        ConfigError, parse_toml, "\ufeffa = 1", "text").value)
    # an integer beyond float range where a float is expected: the key and the reason
    with pytest.raises(ConfigError) as info:
        load_scenario(str(tmp_path / "huge.toml"))
    assert info.value.key == "simulation.duration"
    assert "integer of about 401 digits, beyond the floating-point range" in str(info.value)
    for name in ("dir.toml", "link.toml", "bom.toml", "arrays.toml", "inline.toml",
                 "dotted.toml", "huge.toml"):
        _cli_refuses(tmp_path, tmp_path / name, name, (cases.get(name) or "401 digits")[:20])

    # permission denied (root reads anything, so fail the open itself): a message, no traceback
    good = tmp_path / "good.toml"
    good.write_text(SCEN1)

    def denied(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "open", denied)
    with pytest.raises(ConfigError) as info:
        read_toml(good)
    assert str(info.value) == f"{good}: cannot be read (Permission denied)"
    _cli_refuses(tmp_path, good, "good.toml", "cannot be read (Permission denied)")


# --- 5. truncated normals: exact inverse CDF, one uniform per draw ----------------------------

def _study(spread: dict) -> Study:
    return Study.model_validate({"vehicle": {"mass": spread},
                                 "initial_state": {"x": {"absolute": 0.1}}})


def test_truncated_normal_is_bounded_work():
    vehicle = load_vehicle("A")
    nominal = float(vehicle.mass)
    sigma = 0.1 * nominal
    x0 = np.zeros(12)
    # truncate = 1e-12 hung forever by rejection (one accepted draw in ~1e12); now each draw
    # reads one uniform, whatever the truncation (bounded work, checked by what it reads, not by
    # a clock: the generator right after it gives the next quantity's draw)
    _, _, _, drawn, _ = sample_runs(_study({"relative": 0.1, "distribution": "normal",
                                            "truncate": 1e-12}), vehicle, x0, 500, 3)
    for i, child in enumerate(np.random.SeedSequence(3).spawn(500)[:20]):
        rng = np.random.default_rng(child)
        assert drawn[i]["mass"] == nominal + sigma * truncated_normal(rng.random(), 1e-12)
        assert drawn[i]["x0_x"] == 0.1 * (2.0 * rng.random() - 1.0)
    dev = np.array([d["mass"] for d in drawn]) - nominal
    assert np.all(np.abs(dev) <= 1e-12 * sigma + math.ulp(nominal))
    assert np.std(dev) > 0.3e-12 * sigma  # spread over the interval, not collapsed onto nominal
    # the draw is the inverse CDF at one uniform of the run's generator, and the next draw
    # (the uniform x0 spread) reads the generator right after that single uniform
    study = _study({"relative": 0.1, "distribution": "normal", "truncate": 3.0})
    _, _, _, drawn, _ = sample_runs(study, vehicle, x0, 2000, 7)
    for i, child in enumerate(np.random.SeedSequence(7).spawn(2000)[:20]):
        rng = np.random.default_rng(child)
        assert drawn[i]["mass"] == nominal + sigma * truncated_normal(rng.random(), 3.0)
        assert drawn[i]["x0_x"] == 0.1 * (2.0 * rng.random() - 1.0)
    z = (np.array([d["mass"] for d in drawn]) - nominal) / sigma
    assert np.all(np.abs(z) <= 3.0) and abs(z.mean()) < 0.07 and abs(z.std() - 0.9866) < 0.05
    # symmetric, inside the bound, finite at the ends of [0, 1) for any truncation
    for a in (5e-324, 1e-12, 0.5, 3.0, 8.0, 40.0, 1e300):
        lo, hi = truncated_normal(0.0, a), truncated_normal(1.0 - 2.0**-53, a)
        assert lo == -hi and -a <= lo < 0 < hi <= a and hi < 9
        assert truncated_normal(0.25, a) == -truncated_normal(0.75 - 2.0**-53, a)
    # the untruncated normal and the uniform read the generator exactly as before
    _, _, _, drawn, _ = sample_runs(_study({"relative": 0.1, "distribution": "normal"}),
                                    vehicle, x0, 5, 11)
    for i, child in enumerate(np.random.SeedSequence(11).spawn(5)):
        rng = np.random.default_rng(child)
        assert drawn[i]["mass"] == nominal + sigma * rng.standard_normal()
        assert drawn[i]["x0_x"] == 0.1 * (2.0 * rng.random() - 1.0)

