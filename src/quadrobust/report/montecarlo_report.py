"""Monte Carlo and sweep report sections: tables, figures, worst runs."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.engine.simulate import simulate_batch
from quadrobust.plots import montecarlo as mcplots
from quadrobust.plots.captions import caption, kind_of
from quadrobust.plots.figures import save
from quadrobust.report import metric_units
from quadrobust.report.render import Block, fmt, write_report


def _pct(x: float) -> float:
    return x * 100.0


def _ci(low: float, high: float, scale: float = 1.0) -> str:
    if math.isnan(low) or math.isnan(high):
        return "n/a"
    return f"{fmt(low * scale)} to {fmt(high * scale)}"


def _reasons(rows: list[dict], controller: str) -> str:
    """The divergence statuses of a controller's runs, counted (the time stripped)."""
    found = Counter(r["status"].split(" at t = ")[0].removeprefix("diverged: ")
                    for r in rows if r["controller"] == controller and r["status"] != "ok")
    return "; ".join(f"{n} x {why}" for why, n in found.most_common()) or "none"


def count_blocks(summary: list[dict], rows: list[dict] | None, failure: str) -> list[Block]:
    """Runs per controller: the counts, the failure and divergence rates and their Wilson
    intervals, and why the diverged runs diverged."""
    if not summary:
        return []
    level = f"{summary[0]['confidence']:.0%}"
    firsts = [r for r in summary if r["metric"] == summary[0]["metric"]]
    blocks: list[Block] = [("h", 2, "Runs per controller")]
    blocks.append(("p", f"Counts of runs; failure = {failure}. Rates are over all runs, with "
                   f"{level} Wilson score intervals (Wilson 1927), which stay inside 0-100 % "
                   "and keep their coverage with no or every run failing."))
    headers = ["controller", "runs", "completed", "diverged", "failed", "failure rate [%]",
               f"failure rate {level} CI [%]", "divergence rate [%]",
               f"divergence rate {level} CI [%]"]
    blocks.append(("table", headers, [
        [r["controller"], r["runs"], r["completed"], r["diverged"], r["failed"],
         _pct(r["failure_rate"]), _ci(r["failure_rate_low"], r["failure_rate_high"], 100.0),
         _pct(r["divergence_rate"]),
         _ci(r["divergence_rate_low"], r["divergence_rate_high"], 100.0)] for r in firsts]))
    if rows is not None:
        blocks.append(("list", [f"{r['controller']} diverged: {_reasons(rows, r['controller'])}"
                                for r in firsts]))
    return blocks


def summary_blocks(summary: list[dict], failure: str, rows: list[dict] | None = None,
                   note: str = "") -> list[Block]:
    """The counts, then one table per metric over the completed runs, units in the headers."""
    blocks = count_blocks(summary, rows, failure)
    if not summary:
        return blocks
    level = f"{summary[0]['confidence']:.0%}"
    blocks.append(("h", 2, "Statistics over the completed runs"))
    blocks.append(("p", "Over the runs that completed with a finite value (n; excluded: "
                   "completed runs whose value is not finite). CVaR10 = mean of the worst 10 % "
                   f"of the runs. Intervals at {level}: {note or 'see run.toml'}."))
    for m in dict.fromkeys(r["metric"] for r in summary):
        info = metric_units.METRICS.get(m)
        unit = f" [{info.unit}]" if info else ""
        blocks.append(("h", 3, f"{info.label if info else m}{unit} ({m})"))
        headers = ["controller", "n", "excluded", f"mean{unit}", f"mean {level} CI{unit}",
                   f"std{unit}", f"median{unit}", f"p95{unit}", f"p95 {level} CI{unit}",
                   f"CVaR10{unit}", f"CVaR10 {level} CI{unit}"]
        blocks.append(("table", headers, [
            [r["controller"], r["n"], r["excluded"], r["mean"], _ci(r["mean_low"], r["mean_high"]),
             r["std"], r["median"], r["p95"], _ci(r["p95_low"], r["p95_high"]), r["cvar10"],
             _ci(r["cvar10_low"], r["cvar10_high"])] for r in summary if r["metric"] == m]))
    return blocks


def _precision_line(precision: str) -> str:
    return (f"The runs flew in {precision} arithmetic (--precision): faster, and within the "
            "errors against float64 that docs/lanes.md states, not the bits of a float64 study.")


def _worst_traces(loaded, controllers, rows, plan, nominal, precision="float64") -> dict[str, Any]:
    traces = {}
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        if not mine:
            continue
        worst = max(mine, key=lambda r: (r["status"] != "ok", r["rmse_pos"]))
        i = worst["run"]
        res = simulate_batch(loaded, c, plants=plan.plants[i:i + 1],
                             nominals=nominal[None, :], x0=plan.x0[i:i + 1],
                             dist_scale=plan.scales[i:i + 1],
                             gains=plan.gains[c][i:i + 1] if plan.gains and c in plan.gains
                             else None, log_every=10, precision=precision,
                             **plan.streams(slice(i, i + 1)))
        log = res.logs[0][: int(res.status[0, 3])]
        col = {n: log[:, k] for k, n in enumerate(res.columns)}
        e = np.sqrt((col["x"] - col["x_ref"]) ** 2 + (col["y"] - col["y_ref"]) ** 2
                    + (col["z"] - col["z_ref"]) ** 2)
        traces[c] = (col["t"], np.maximum(e, 1e-9), i)
    return traces


def write_montecarlo_report(folder: Path, loaded, controllers: list[str], rows: list[dict],
                            summary: list[dict], study, plan, base, seed: int,
                            precision: str = "float64") -> None:
    figs = folder / "figures"
    figs.mkdir()
    blocks: list[Block] = [("h", 1, f"Monte Carlo study '{study.study.name}' on {loaded.name}")]
    n = plan.plants.shape[0]
    blocks.append(("p", f"{n} sampled plants x {len(controllers)} controllers, root seed {seed}, "
                   f"{study.study.sampling.replace('_', ' ')} sampling; every controller flies "
                   "the same plants and the same wind and sensor noise (common random "
                   "numbers) and keeps the nominal model of the scenario's vehicle."))
    if precision != "float64":
        blocks.append(("p", _precision_line(precision)))
    from quadrobust.analysis.intervals import method_note
    from quadrobust.analysis.study_variation import what_varies
    from quadrobust.scenario.compile import compile_scenario

    varied = [f"{k}: {fmt(v.model_dump(exclude_none=True))}" for k, v in study.vehicle.items()]
    varied += [f"initial {k}: {fmt(v.model_dump(exclude_none=True))}"
               for k, v in study.initial_state.items()]
    if study.disturbance.spread is not None:
        varied.append(f"disturbance scale: {fmt(study.disturbance.model_dump(exclude_none=True))}")
    varied += [f"varies between the runs: {v}" for v in
               what_varies(study, loaded.vehicle, compile_scenario(loaded))
               if v.startswith(("turbulence", "sensor", "weather"))]
    tau = study.actuators.motor_time_constant
    if tau is not None:
        varied.append(f"motor time constant: uniform from {tau.min:g} to {tau.max:g} s per run "
                      "(in place of the scenario's [actuators])")
    blocks.append(("list", varied or ["nothing varies: one nominal run per controller"]))
    failure = f"diverged, or whole-run 3-D position RMSE > {study.failure.max_rmse_pos} m"
    blocks += summary_blocks(summary, failure, rows, method_note(study.statistics.confidence))
    paths = save(mcplots.distributions(rows, controllers), figs / "distributions")
    sampled = [k for k in plan.labels[0]] if plan.labels and plan.labels[0] else []
    if len(sampled) >= 2:
        paths += save(mcplots.robustness_map(rows, controllers, sampled[0], sampled[1]),
                      figs / "robustness_map")
    else:
        blocks.append(("p", "Robustness map: needs at least two varied quantities."))
    traces = _worst_traces(loaded, controllers, rows, plan, base.pack(), precision)
    paths += save(mcplots.worst_runs(traces), figs / "worst_runs")
    blocks.append(("h", 2, "Figures"))
    blocks += [("img", p, caption(kind_of(p.stem), loaded.name, controllers)
                + (f" Metric: {mcplots.metric_label('rmse_pos')}."
                   if kind_of(p.stem) == "robustness_map" else ""))
               for p in paths if p.suffix == ".png"]
    write_report(blocks, folder, f"Monte Carlo: {study.study.name}")


def axis_header(name: str) -> str:
    """A sweep axis with its unit (the figures' axis label, plots/montecarlo.py)."""
    return mcplots.axis_label(name)


def write_sweep_report(folder: Path, loaded, controllers: list[str], rows: list[dict],
                       axes: list[str], metric: str, precision: str = "float64") -> None:
    figs = folder / "figures"
    figs.mkdir()
    blocks: list[Block] = [("h", 1, f"Sweep over {' x '.join(axes)} on {loaded.name}")]
    if precision != "float64":
        blocks.append(("p", _precision_line(precision)))
    if len(axes) == 1:
        paths = save(mcplots.sweep_lines(rows, controllers, axes[0], metric), figs / "sweep")
    else:
        paths = save(mcplots.sweep_maps(rows, controllers, axes[0], axes[1], metric),
                     figs / "sweep")
    counts = []
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        bad = [r for r in mine if r["status"] != "ok"]
        first = ", ".join(f"{a}={bad[0][a]:g}" for a in axes) if bad else "-"
        counts.append([c, len(mine), len(mine) - len(bad), len(bad), first, _reasons(rows, c)])
    blocks.append(("h", 2, "Grid points per controller"))
    blocks.append(("p", "A sweep flies each grid point once, with the scenario's own wind and "
                   "noise: its numbers carry no sampling error, so they have no confidence "
                   "intervals (a Monte Carlo study gives them)."))
    blocks.append(("table", ["controller", "grid points", "completed", "diverged",
                             "first diverged at", "why"], counts))
    cols = [*axes, "controller", "status", metric, "rmse_psi", "tv_u_m", "peak_omega"]
    headers = [axis_header(c) if c in axes else c for c in cols]
    blocks.append(("h", 2, "Grid points"))
    blocks.append(("table", headers, [[r[k] for k in cols] for r in rows]))
    blocks.append(("h", 2, "Figures"))
    blocks += [("img", p, caption("sweep", loaded.name, controllers)
                + (f" Metric: {mcplots.metric_label(metric)}." if len(axes) > 1 else
                   f" Metric: {mcplots.metric_label(metric)}, log axis."))
               for p in paths if p.suffix == ".png"]
    write_report(blocks, folder, "Sweep")
