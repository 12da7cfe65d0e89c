"""The figures: every kind written, the style table, the reference on top, units, the rotor
limits at the vehicle's values, the sweep maps' colour scales, captions, and the parallel
writer giving the same bytes as the serial one."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from quadrobust.analysis.runs import analyse
from quadrobust.engine.simulate import simulate
from quadrobust.experiments.reproduce import run_compare
from quadrobust.plots import captions, controls, diagnostics, figures, montecarlo, style
from quadrobust.plots.data import from_record
from quadrobust.plots.study import write_figures
from quadrobust.plots.writer import SCENARIO_KINDS, scenario_tasks, write_tasks
from quadrobust.scenario.config import load_scenario

CONTROLLERS = ["bsc", "smc", "pidsmc"]
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def records():
    """Scenario 1 for 6 s: the first disturbance onset (5 s) and SMC's chattering after it."""
    s = load_scenario("scenario1", duration=6.0)
    return [analyse(simulate(s, c), s) for c in CONTROLLERS]


@pytest.fixture(scope="module")
def compare_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "out"
    seen = []
    run_compare("scenario1", CONTROLLERS, out, {}, None, 6.0,
                progress=lambda d, t, w: seen.append((d, t, w)))
    return out, seen


def test_compare_writes_every_kind_with_progress(compare_out):
    out, seen = compare_out
    stems = {p.stem for p in (out / "figures").glob("*.png")}
    assert stems == {f"scenario1_{k}" for k in SCENARIO_KINDS}
    assert {"rotors", "chattering"} <= set(SCENARIO_KINDS)
    for stem in stems:
        png = (out / "figures" / f"{stem}.png").read_bytes()
        assert png[:8] == PNG and len(png) > 10_000
        assert (out / "figures" / f"{stem}.pdf").read_bytes()[:4] == b"%PDF"
    figs = [s for s in seen if s[2].startswith("figures: ")]
    total = figs[-1][1]
    assert total == len(SCENARIO_KINDS) + 1  # + the weather figures of the scenario (none)
    assert [d for d, t, _ in figs] == list(range(total + 1))  # 0, 1, ... total, one by one
    assert {w for _, _, w in figs} >= {f"figures: scenario1 {k}" for k in SCENARIO_KINDS}


def test_reference_drawn_on_top_and_commands_beside_the_angles(records):
    fig = figures.states(records, "t")
    for ax, (q, _, _) in zip(fig.axes, figures.STATE_PANELS, strict=True):
        lines = ax.get_lines()
        if q in ("phi", "theta"):  # the outer loop's commands, dotted, one per controller
            dotted = [ln for ln in lines if ln.get_linestyle() == ":" and
                      ln.get_label() != "disturbance onset"]
            assert len(dotted) == len(CONTROLLERS), q
            continue
        ref = [ln for ln in lines if ln.get_label() == "reference"]
        assert len(ref) == 1, q
        others = [ln.get_zorder() for ln in lines if ln is not ref[0]]
        assert ref[0].get_zorder() > max(others), q
        assert ref[0].get_color() == "black" and ref[0].get_linewidth() >= 1.5
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"reference", "disturbance onset", "BsC", "SMC", "PIDSMC"} <= set(labels)


def test_every_controller_has_its_own_colour_dashes_and_marker(records):
    table = [*style.CONTROLLER_STYLE.values(), *style.FALLBACK_STYLES]
    triples = {(s.color, str(s.linestyle), s.marker) for s in table}
    assert len(triples) == len(table)
    assert len({s.color for s in table}) == len(table)  # colour alone tells them apart too
    assert len({s.marker for s in table}) == len(table)  # and the marker alone, in greyscale
    fig = figures.states(records, "t")
    drawn = {}
    for ln in fig.axes[0].get_lines():
        if ln.get_label() in ("BsC", "SMC", "PIDSMC"):
            drawn[ln.get_label()] = (ln.get_color(), str(ln.get_linestyle()), ln.get_marker())
    assert len(set(drawn.values())) == 3


def test_sliding_axes_are_one_quantity_each_with_units(records):
    fig = diagnostics.sliding_variables(records, "t")
    axes = [ax for ax in fig.axes if ax.get_ylabel()]
    assert len(axes) == 6 * 3  # one column per controller, one row per channel
    for ax in axes:
        assert re.search(r"\[(m/s|rad/s)\]$", ax.get_ylabel()), ax.get_ylabel()
        assert len(ax.get_lines()) >= 1
    symbols = {ax.get_ylabel().split("_")[0] for ax in axes}
    assert symbols == {"e1", "s", "\u03c3"}


def test_metric_bars_are_linear_and_labelled():
    rows = [{"controller": c, "rmse_pos": v, "rmse_psi": 0.1, "tv_u_m": 1.0, "ci_u_phi": 1.0,
             "energy_u_phi": 1.0, "peak_omega": w}
            for c, v, w in (("bsc", 0.3, 716.0), ("smc", 0.1, 745.0), ("pidsmc", 0.09, 729.0))]
    fig = diagnostics.metrics_bars(rows, "t")
    peak = fig.axes[5]
    assert peak.get_yscale() == "linear" and peak.get_ylim()[0] == 0.0
    heights = [p.get_height() for p in peak.patches]
    assert heights == [716.0, 745.0, 729.0]
    assert 716 / 729 == pytest.approx(heights[0] / heights[2])  # drawn to scale from zero
    assert {t.get_text() for t in peak.texts} == {"716", "745", "729"}


def test_rotor_limits_at_the_vehicles_values_and_infeasible_share(records):
    plant = records[0].result.config["plant"]
    # omega_max = sqrt(T/W) * sqrt(m g / (4 b)) (spec §5 hover speed), omega_min as configured
    omega_max = math.sqrt(plant.rotor_limits.thrust_to_weight * plant.mass * plant.gravity
                          / (4 * plant.thrust_factor))
    fig = controls.rotors(records, "t")
    grid = [ax for ax in fig.axes if ax.get_xlabel() or ax.get_ylabel() or ax.get_title()]
    assert len(fig.axes) == 4 * len(CONTROLLERS) and grid
    for ax in fig.axes:
        limits = sorted(ln.get_ydata()[0] for ln in ax.get_lines()
                        if ln.get_linestyle() == "--" and ln.get_color() == "black")
        assert limits == pytest.approx([plant.rotor_limits.omega_min, omega_max], rel=1e-12)
    for col, r in enumerate(records):  # the title's share is the metrics' infeasible fraction
        title = fig.axes[col].get_title()
        m = re.search(r"infeasible (< )?([\d.]+) %", title)
        share = float(m.group(2))
        want = 100 * r.summary["infeasible_fraction"]
        assert share == pytest.approx(want, rel=0.05, abs=0.1)
        assert (share == 0.0) == (want == 0.0)  # a short infeasible spike is not '0 %'


def test_share_text_says_zero_only_for_none():
    assert controls.share_text(0.0) == "0 %"
    assert controls.share_text(0.04) == "< 0.1 %"
    assert controls.share_text(0.4) == "0.4 %"
    assert controls.share_text(92.3) == "92 %"


def test_chattering_zoom_shows_every_sample_after_the_onset(records):
    t0, t1 = controls.zoom_window(records)
    assert (t0, t1) == pytest.approx((5.0, 5.2))
    fig = controls.chattering(records, "t")
    smc = [ln for ln in fig.axes[1].get_lines() if ln.get_label() == "SMC"][0]
    dt = records[0].loaded.config.simulation.control_period
    assert len(smc.get_xdata()) == pytest.approx(0.2 / dt + 1, abs=1)
    assert smc.get_drawstyle() == "steps-post"


def _sweep_rows(nan_for: str | None):
    rows = []
    for c in CONTROLLERS:
        for x in (0.0, 1.0):
            for y in (0.0, 1.0, 2.0):
                bad = c == nan_for and x == 1.0 and y == 2.0
                rows.append({"controller": c, "a": x, "b": y, "status": "diverged" if bad
                             else "ok", "rmse_pos": (10.0 if c == "smc" else 1.0) + x + y})
    return rows


@pytest.mark.parametrize("nan_for", [None, "bsc"])
def test_sweep_map_colour_scale_per_controller_and_the_diverged_note(nan_for):
    fig = montecarlo.sweep_maps(_sweep_rows(nan_for), CONTROLLERS, "a", "b", "rmse_pos")
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == len(CONTROLLERS)
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    for ax, c in zip(maps, CONTROLLERS, strict=True):
        mesh = ax.collections[0]
        finite = [r["rmse_pos"] for r in _sweep_rows(nan_for)
                  if r["controller"] == c and r["status"] == "ok"]
        assert mesh.norm.vmin == min(finite) and mesh.norm.vmax == max(finite)
        assert ("blank: diverged" in ax.get_title()) == (c == nan_for)


def test_a_sweep_lines_diverged_marks_sit_below_every_value():
    """The x of a diverged point is drawn in a strip at the foot of the log axis, one height per
    controller: the axis is lowered so that no completed point's value lies in that strip (the
    last controller's marks sat beside another line's values and read as one)."""
    import math

    rows = []
    for i, c in enumerate(CONTROLLERS):
        for x in range(6):  # the lowest value of the plot beside the diverged points
            bad = c == CONTROLLERS[-1] and x >= 4
            rows.append({"controller": c, "p": float(x), "status": "diverged" if bad else "ok",
                         "rmse_pos": 0.3 * (1.0 + 0.01 * x) * (1.0 + 2.0 * i)})
    fig = montecarlo.sweep_lines(rows, CONTROLLERS, "p", "rmse_pos")
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    marks = [ln for ln in ax.lines if ln.get_marker() == "x"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == 2
    height = float(marks[0].get_ydata()[0])  # axis fraction
    lowest = min(r["rmse_pos"] for r in rows if r["status"] == "ok")
    at = (math.log(lowest) - math.log(lo)) / (math.log(hi) - math.log(lo))
    assert at > height + 0.02
    calm = montecarlo.sweep_lines([{**r, "status": "ok"} for r in rows], CONTROLLERS, "p",
                                  "rmse_pos")
    assert calm.axes[0].get_ylim()[0] > lo  # lowered only where marks are drawn


def test_parallel_writer_gives_the_serial_bytes(records, tmp_path):
    a, b = tmp_path / "serial", tmp_path / "parallel"
    a.mkdir()
    b.mkdir()
    kinds = ("states", "chattering", "rotors")
    rows = [r.summary for r in records]
    write_tasks(scenario_tasks(records, rows, a, "t", kinds=kinds), workers=1)
    write_tasks(scenario_tasks(records, rows, b, "t", kinds=kinds), workers=2)
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and len(names) == 2 * len(kinds)
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n


def test_tuned_runs_get_their_own_figures_and_captions(tmp_path):
    s = load_scenario("scenario2", duration=1.0)
    recs = [analyse(simulate(s, c), s, variant=v) for v in ("baseline", "tuned")
            for c in ("bsc", "smc")]
    out = write_figures(recs, tmp_path, workers=1)
    assert set(out) == {"scenario2", "scenario2_tuned"}
    stems = {p.stem for p in out["scenario2_tuned"]}
    assert stems == {f"scenario2_tuned_{k}" for k in SCENARIO_KINDS}
    text = captions.caption(captions.kind_of("scenario2_tuned_states"), "Scenario 2",
                            ["bsc", "smc"], captions.variant_of("scenario2_tuned_states"))
    assert "Tuned runs" in text and "BsC and SMC" in text and "Scenario 2" in text
    assert captions.chapter_figure("scenario2", "states", "tuned") == ""


def test_captions_cover_every_kind_and_the_chapter_numbers():
    for kind in (*SCENARIO_KINDS, "wind", "turbulence_spectrum", "measured", "sweep",
                 "distributions", "robustness_map", "worst_runs", "places", "sensitivity",
                 "entry", "convergence"):
        text = captions.caption(kind, "Title T", ["bsc", "smc"])
        assert "{" not in text and text.endswith(".")
        if "{controllers}" in captions.CAPTIONS[kind]:
            assert "BsC and SMC" in text, kind
        if "{title}" in captions.CAPTIONS[kind]:
            assert "Title T" in text, kind
    assert captions.CHAPTER_FIGURE[("scenario1", "trajectory3d")] == "Fig. 5"
    assert captions.CHAPTER_FIGURE[("scenario2", "inputs")] == "Fig. 7"
    assert captions.chapter_figure("scenario1", "states") == "Fig. 3"
    cases = {"scenario1_states": ("states", ""), "helix_turbulence_turbulence_spectrum":
             ("turbulence_spectrum", ""), "scenario2_smc_measured": ("measured", ""),
             "scenario1_rigid_body_rotors": ("rotors", "rigid_body"),
             "entry_helix": ("entry", ""), "sweep": ("sweep", ""), "unknown_thing": ("", "")}
    for stem, (kind, variant) in cases.items():
        assert (captions.kind_of(stem), captions.variant_of(stem)) == (kind, variant), stem


def test_a_switching_signal_is_drawn_as_an_envelope():
    t = np.arange(80_001) * 1e-3
    smooth, switching = np.sin(t), np.sign(np.sin(500 * t))
    assert not style.chatters(smooth) and style.chatters(switching)
    tm, lo, hi, mean = style.bins(t, switching)
    assert 0.95 * style.MAX_POINTS // 2 <= tm.size <= style.MAX_POINTS // 2
    assert np.all(lo[1:-1] == -1.0) and np.all(hi[1:-1] == 1.0)


def test_figure_data_crosses_to_a_worker(records, tmp_path):
    """A RunRecord holds compiled controllers; the task holds plain arrays, and only the
    columns its figure draws."""
    import pickle

    run = from_record(records[1])
    assert run.omega_max == records[1].result.config["plant"].omega_max
    task = scenario_tasks(records, [], tmp_path, "t", kinds=("rotors",))[0]
    back = pickle.loads(pickle.dumps(task))
    assert set(back.runs[1].columns) == {*(f"w{i}" for i in range(1, 5)),
                                         *(f"w{i}_cmd" for i in range(1, 5))}
    np.testing.assert_array_equal(back.runs[1]["w1"], records[1].result["w1"])


def test_onsets_are_told_apart_from_the_dotted_commands(records):
    """The commands phi_d, theta_d are dotted; the onsets must not be (the legend showed two
    identical dotted grey samples)."""
    assert style.ONSET["ls"] != ":"
    fig = figures.states(records, "t")
    legend = fig.legends[0]
    styles = {t.get_text(): h.get_linestyle() for t, h in
              zip(legend.get_texts(), legend.legend_handles, strict=True)}
    onset = styles["disturbance onset"]
    command = next(v for k, v in styles.items() if k.startswith("commands"))
    assert onset != command
    assert "solid grey verticals" in captions.caption("states", "T", CONTROLLERS)
    fig = diagnostics.sliding_variables(records, "t")  # onsets drawn between the controllers
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    assert names[-1] == "disturbance onset" and names[:3] == ["BsC", "SMC", "PIDSMC"]


def test_input_envelope_note_looks_at_every_input():
    t = np.arange(80_001) * 1e-3
    smooth, switching = np.sin(t), np.sign(np.sin(500 * t))
    note = style.envelope_note(["bsc", "smc"], [[smooth, smooth], [smooth, switching]])
    assert "SMC" in note and "BsC" not in note  # SMC's second input switches
    assert style.envelope_note(["bsc"], [smooth]) == ""
    assert "SMC's" not in captions.caption("inputs", "T", CONTROLLERS)  # no fixed name


def test_sliding_titles_and_caption_state_the_error_signs(records):
    fig = diagnostics.sliding_variables(records, "t")
    titles = " ".join(ax.get_title() for ax in fig.axes)
    assert "e = r - q" in titles and "e = q - r" in titles
    text = captions.caption("sliding", "T", CONTROLLERS)
    assert "e = r - q" in text and "e = q - r" in text


def test_sweep_and_study_axes_carry_units():
    rows = [{**r, "mass": r["a"], "disturbance_scale": r["b"]} for r in _sweep_rows(None)]
    fig = montecarlo.sweep_maps(rows, CONTROLLERS, "mass", "disturbance_scale", "rmse_pos")
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert maps[0].get_xlabel() == "mass [kg]"
    assert maps[0].get_ylabel() == "disturbance_scale [-]"
    assert all("3-D RMSE [m]" in b.get_ylabel() for b in bars)
    line = montecarlo.sweep_lines(rows, CONTROLLERS, "mass", "rmse_pos")
    assert line.axes[0].get_ylabel() == "3-D RMSE [m]" and line.axes[0].get_xlabel() == \
        "mass [kg]"
    mc = montecarlo.robustness_map([{**r, "Ixx": r["a"], "Iyy": r["b"]} for r in rows],
                                   CONTROLLERS, "Ixx", "Iyy")
    assert mc.axes[0].get_xlabel() == "Ixx [kg m^2]" and mc.axes[0].get_ylabel() == \
        "Iyy [kg m^2]"


def test_distribution_boxes_have_hatches_and_black_medians():
    rows = [{"controller": c, "status": "ok", **{k: 1.0 + i + 0.1 * j for k, _ in
                                                  montecarlo.DIST_METRICS}}
            for i, c in enumerate(CONTROLLERS) for j in range(5)]
    fig = montecarlo.distributions(rows, CONTROLLERS)
    ax = fig.axes[0]
    hatches = [p.get_hatch() for p in ax.patches]
    assert len(set(hatches)) == len(CONTROLLERS)
    medians = [ln for ln in ax.get_lines() if ln.get_color() == "black" and ln.get_lw() >= 1.2]
    assert len(medians) == len(CONTROLLERS)


def test_league_entry_lines_have_dashes_and_markers_and_an_outside_legend():
    from types import SimpleNamespace

    from quadrobust.plots import league

    t = np.linspace(0, 10, 500)
    flights = [SimpleNamespace(controller=c, t=t, error=np.exp(-2 * t) * (i + 1), failed=0, runs=1)
               for i, c in enumerate(["bsc", "smc", "pidsmc", "pid", "se3", "stsmc", "adrc",
                                      "lqr"])]
    fig = league.entry_figure("e", flights)
    lines = fig.axes[0].get_lines()
    assert len({(str(ln.get_linestyle()), ln.get_marker()) for ln in lines}) == 8
    assert not fig.axes[0].get_legend() and fig.legends  # under the axis, not over the traces
    assert "drawn at it" in fig.axes[0].get_title()  # exp(-20) is below the 1e-6 m floor


def test_league_sensitivity_legend_names_the_marks_outside_the_axes():
    from quadrobust.plots import league

    names = ["bsc", "smc", "pidsmc"]
    sens = {"first_share": {"bsc": 0.5, "smc": 0.0, "pidsmc": 0.5},
            "place_range": {"bsc": [1, 2], "smc": [2, 3], "pidsmc": [1, 3]},
            "mean_place": {"bsc": 1.5, "smc": 2.8, "pidsmc": 1.7}, "draws": 10}
    fig = league.sensitivity_figure(names, sens, np.array([1, 3, 2]))
    assert not fig.axes[1].get_legend() and fig.legends
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert labels == {"range of places", "mean place", "place at the stated weights"}
