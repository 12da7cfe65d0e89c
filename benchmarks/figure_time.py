"""What writing the figures of `compare` and `reproduce` costs: the old serial path (the
figure module of an earlier commit, read with `git show`) against the new one, serial and in a
process pool, on the same runs, in alternating rounds (this machine's speed drifts).

Run:  python benchmarks/figure_time.py [--scenarios scenario1,scenario2] [--rounds 3]
                                       [--workers N] [--old-ref 2581753]
      python benchmarks/figure_time.py --reproduce [--rounds 2]

Each round: the old scenario_figures of --old-ref (6 figures per scenario, PNG + PDF), the new
writer with 1 worker and with --workers (default os.cpu_count(); 8 figures per scenario), each
into a fresh folder; then the new serial and parallel folders compared byte for byte. Prints
the seconds of each path per round and their medians, and the per-figure times of the new
serial path. --reproduce: the figure phase of `quadrobust reproduce` (its runs): the old
write_study's figure loop (old scenario_figures of the baseline runs, then the weather figures
serially) against plots/study.py write_figures with its default workers.
Not part of the test suite; results go in docs/benchmarks.md with the machine.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def old_module(ref: str):
    """The plots/figures.py of commit `ref` as a module (its own imports must still exist)."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:src/quadrobust/plots/figures.py"],
                         capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp(prefix="oldfig-")) / "old_figures.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("old_figures", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="scenario1,scenario2")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--old-ref", default="2581753")
    ap.add_argument("--reproduce", action="store_true")
    args = ap.parse_args()
    if args.reproduce:
        return reproduce_phase(args)

    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.plots.writer import scenario_tasks, write_one, write_tasks
    from quadrobust.scenario.config import load_scenario

    old = old_module(args.old_ref)
    groups = []
    for name in args.scenarios.split(","):
        s = load_scenario(name)
        recs = [analyse(simulate(s, c), s) for c in ("bsc", "smc", "pidsmc")]
        groups.append((recs, s.config.scenario.title or name))
    print(f"{platform.node()}, {os.cpu_count()} cores, python {platform.python_version()}; "
          f"{args.scenarios}, {[g[0][0].result.t.size for g in groups]} samples per run")

    times: dict[str, list[float]] = {"old serial": [], "new serial": [],
                                     f"new {args.workers} workers": []}
    per_figure: dict[str, list[float]] = {}
    for rnd in range(args.rounds):
        base = Path(tempfile.mkdtemp(prefix="figtime-"))
        folders = {k: base / str(i) for i, k in enumerate(times)}
        for f in folders.values():
            f.mkdir()
        t0 = time.perf_counter()
        for recs, title in groups:
            old.scenario_figures(recs, [r.summary for r in recs], folders["old serial"], title)
        times["old serial"].append(time.perf_counter() - t0)
        for key, workers in (("new serial", 1), (f"new {args.workers} workers", args.workers)):
            tasks = [t for recs, title in groups for t in
                     scenario_tasks(recs, [r.summary for r in recs], folders[key], title)]
            t0 = time.perf_counter()
            if workers == 1:  # one by one, to time each figure too
                for task in tasks:
                    a = time.perf_counter()
                    write_one(task)
                    per_figure.setdefault(task.label, []).append(time.perf_counter() - a)
            else:
                write_tasks(tasks, workers)
            times[key].append(time.perf_counter() - t0)
        serial, parallel = (sorted(folders[k].iterdir()) for k in list(times)[1:])
        same = [a.name == b.name and a.read_bytes() == b.read_bytes()
                for a, b in zip(serial, parallel, strict=True)]
        print(f"round {rnd + 1}: " + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in times.items())
              + f"; serial and parallel files identical: {all(same)} ({len(same)} files)")
    print("median: " + ", ".join(f"{k} {statistics.median(v):.2f} s" for k, v in times.items()))
    print("new serial, per figure (median, PNG + PDF):")
    for label, v in per_figure.items():
        print(f"  {label:28s} {statistics.median(v):.2f} s")
    return 0


def reproduce_phase(args: argparse.Namespace) -> int:
    from quadrobust.experiments.reproduce import (
        CHAPTER_CASES,
        CONTROLLERS,
        REAL_PLANT_CASES,
        WEATHER_CASES,
        WEATHER_VARIANT,
    )
    from quadrobust.experiments.study import run_cases
    from quadrobust.plots.study import write_figures
    from quadrobust.plots.weather import weather_figures
    from quadrobust.plots.writer import default_workers

    old = old_module(args.old_ref)
    records = run_cases(CHAPTER_CASES + REAL_PLANT_CASES + WEATHER_CASES, CONTROLLERS, None)
    print(f"{platform.node()}, {os.cpu_count()} cores; reproduce's {len(records)} runs; "
          f"default workers now {default_workers(64)}")

    def old_loop(folder: Path) -> int:
        base: dict[str, list] = {}
        for r in records:
            if r.variant == "baseline":
                base.setdefault(r.scenario, []).append(r)
        n = 0
        for name, recs in base.items():
            n += len(old.scenario_figures(recs, [r.summary for r in recs], folder,
                                          recs[0].loaded.config.scenario.title or name))
        wx: dict[str, list] = {}
        for r in records:
            if r.variant in ("baseline", WEATHER_VARIANT):
                wx.setdefault(r.scenario, []).append(r)
        for name, recs in wx.items():
            n += len(weather_figures(recs, folder, recs[0].loaded.config.scenario.title or name))
        return n

    times: dict[str, list[float]] = {"old": [], "new": []}
    for rnd in range(args.rounds):
        counts = {}
        for key in times:
            folder = Path(tempfile.mkdtemp(prefix=f"figrep-{key}-"))
            t0 = time.perf_counter()
            if key == "old":
                counts[key] = old_loop(folder)
            else:
                counts[key] = sum(len(v) for v in write_figures(
                    records, folder, weather_variants=("baseline", WEATHER_VARIANT)).values())
            times[key].append(time.perf_counter() - t0)
        print(f"round {rnd + 1}: old {times['old'][-1]:.2f} s ({counts['old']} files), "
              f"new {times['new'][-1]:.2f} s ({counts['new']} files)")
    print(f"median: old {statistics.median(times['old']):.2f} s, "
          f"new {statistics.median(times['new']):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
