"""Monte Carlo and sweep report sections: tables, figures, worst runs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.engine.simulate import simulate_batch
from quadrobust.plots import montecarlo as mcplots
from quadrobust.plots.figures import save
from quadrobust.report.render import Block, write_report

STAT_COLUMNS = ("controller", "completed", "diverged", "metric", "n", "mean", "std", "median",
                "p95", "cvar10", "failure_rate")


def summary_blocks(summary: list[dict], failure: str) -> list[Block]:
    blocks: list[Block] = [("h", 2, "Summary per controller")]
    blocks.append(("p", f"Statistics over the runs that completed (completed and diverged are "
                   f"counts of runs; n counts the completed runs with a finite value); failure = "
                   f"{failure}; CVaR10 = mean of the worst 10 % of the runs."))
    blocks.append(("table", list(STAT_COLUMNS), [[r[k] for k in STAT_COLUMNS] for r in summary]))
    return blocks


def _worst_traces(loaded, controllers, rows, plan, nominal) -> dict[str, Any]:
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
                             else None, log_every=10)
        log = res.logs[0][: int(res.status[0, 3])]
        col = {n: log[:, k] for k, n in enumerate(res.columns)}
        e = np.sqrt((col["x"] - col["x_ref"]) ** 2 + (col["y"] - col["y_ref"]) ** 2
                    + (col["z"] - col["z_ref"]) ** 2)
        traces[c] = (col["t"], np.maximum(e, 1e-9), i)
    return traces


def write_montecarlo_report(folder: Path, loaded, controllers: list[str], rows: list[dict],
                            summary: list[dict], study, plan, base, seed: int) -> None:
    figs = folder / "figures"
    figs.mkdir()
    blocks: list[Block] = [("h", 1, f"Monte Carlo study '{study.study.name}' on {loaded.name}")]
    n = plan.plants.shape[0]
    blocks.append(("p", f"{n} sampled plants x {len(controllers)} controllers, root seed {seed}; "
                   "every controller flies the same plants (common random numbers) and keeps "
                   "the nominal model of the scenario's vehicle."))
    varied = [f"{k}: {v.model_dump()}" for k, v in study.vehicle.items()]
    varied += [f"initial {k}: {v.model_dump()}" for k, v in study.initial_state.items()]
    if study.disturbance.spread is not None:
        varied.append(f"disturbance scale: {study.disturbance.model_dump()}")
    blocks.append(("list", varied or ["nothing varies (nominal runs)"]))
    failure = f"diverged, or whole-run 3-D position RMSE > {study.failure.max_rmse_pos} m"
    blocks += summary_blocks(summary, failure)
    paths = save(mcplots.distributions(rows, controllers), figs / "distributions")
    sampled = [k for k in plan.labels[0]] if plan.labels and plan.labels[0] else []
    if len(sampled) >= 2:
        paths += save(mcplots.robustness_map(rows, controllers, sampled[0], sampled[1]),
                      figs / "robustness_map")
    else:
        blocks.append(("p", "Robustness map: needs at least two varied quantities."))
    traces = _worst_traces(loaded, controllers, rows, plan, base.pack())
    paths += save(mcplots.worst_runs(traces), figs / "worst_runs")
    blocks.append(("h", 2, "Figures"))
    blocks += [("img", p, p.stem.replace("_", " ")) for p in paths if p.suffix == ".png"]
    write_report(blocks, folder, f"Monte Carlo: {study.study.name}")


def write_sweep_report(folder: Path, loaded, controllers: list[str], rows: list[dict],
                       axes: list[str], metric: str) -> None:
    figs = folder / "figures"
    figs.mkdir()
    blocks: list[Block] = [("h", 1, f"Sweep over {' x '.join(axes)} on {loaded.name}")]
    if len(axes) == 1:
        paths = save(mcplots.sweep_lines(rows, controllers, axes[0], metric), figs / "sweep")
    else:
        paths = save(mcplots.sweep_maps(rows, controllers, axes[0], axes[1], metric),
                     figs / "sweep")
    breaks = []
    for c in controllers:
        bad = [r for r in rows if r["controller"] == c and r["status"] != "ok"]
        breaks.append(f"{c}: {len(bad)} of {sum(r['controller'] == c for r in rows)} grid points "
                      "diverged" + (f", first at {', '.join(f'{a}={bad[0][a]:g}' for a in axes)}"
                                    if bad else ""))
    blocks.append(("list", breaks))
    cols = [*axes, "controller", "status", metric, "rmse_psi", "tv_u_m", "peak_omega"]
    blocks.append(("table", cols, [[r[k] for k in cols] for r in rows]))
    blocks += [("img", p, "sweep") for p in paths if p.suffix == ".png"]
    write_report(blocks, folder, "Sweep")
