"""What Dask costs: a Monte Carlo study in this process against the same study on `local:N`,
side by side in one script, and the per-task overhead that sets the chunk size.

Run:  python benchmarks/cluster_overhead.py [--runs 10000] [--controller bsc] [--workers 2]
                                            [--chunks 256,1024] [--probe 400] [--rounds 3]
      python benchmarks/cluster_overhead.py --cli [--runs 10000]

Default mode (library level, one process holding both):
1. the kernels warmed in this process;
2. --rounds rounds, each: the plan in-process with no cluster alive (experiments/montecarlo.py
   run_plan, chunk 256, Numba on every core), then a fresh cluster and the plan on it at each
   --chunks size, rows checked equal to in-process; the ratio cluster / in-process of each
   round and their median (alternating rounds, because this machine's speed drifts by several
   per cent within minutes);
3. the per-task overhead: --probe tasks of one 10-step run each, on the cluster and in-process,
   (cluster - in-process) / tasks, i.e. per task with the workers in parallel.
--cli: the command line end to end, `quadrobust montecarlo scenario1 --runs N --out A` and the
same with `--cluster local:2 --out B` (default controllers), timed, the two folders compared
byte for byte. Not part of the test suite; results go in docs/benchmarks.md with the machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from quadrobust.analysis.study_config import load_study
from quadrobust.cluster.connect import open_executor
from quadrobust.cluster.executor import InProcess
from quadrobust.cluster.spec import parse_cluster
from quadrobust.engine.simulate import prepare_batch
from quadrobust.experiments.montecarlo import run_plan, study_plan
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario


def peak_rss_mib() -> float:
    """This process's peak resident memory (VmHWM: reset at exec, unlike getrusage's maxrss,
    which a spawned worker inherits from the process it was forked from)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def probe(ex, tasks: int) -> float:
    """Seconds for `tasks` chunks of one 10-step run each through executor `ex`."""
    loaded = load_scenario("scenario1", duration=0.01)
    comp = compile_scenario(loaded)
    setup, runs = prepare_batch(loaded, "bsc", n_runs=1, comp=comp)
    items = ((str(k), setup, runs) for k in range(tasks))
    got = []
    t, _ = timed(lambda: ex.stream(items, lambda key, res: got.append(key)))
    assert len(got) == tasks
    return t


def library(args: argparse.Namespace) -> None:
    loaded = load_scenario("scenario1")
    plan, base = study_plan(load_study(None), loaded, args.runs, 0, None)
    nominal = base.pack()
    here = InProcess()

    def study(ex, chunk):
        return run_plan(loaded, [args.controller], plan, nominal, chunk, executor=ex)

    run_plan(loaded, [args.controller], plan.subset(list(range(4))), nominal, executor=here)
    ratios: dict[int, list[float]] = {c: [] for c in args.chunks}
    ref = None
    for r in range(1, args.rounds + 1):  # alternated, so that drift hits both alike
        # in-process with no cluster alive: idle workers' heartbeats stall a 2-thread kernel
        t_in, rows = timed(lambda: study(here, 256))
        ref = rows if ref is None else ref
        print(f"round {r}: in-process (chunk 256) {t_in:.1f} s", flush=True)
        t_start = time.perf_counter()
        with open_executor(parse_cluster(f"local:{args.workers}")) as ex:
            t_start = time.perf_counter() - t_start
            print(f"round {r}: local:{args.workers} started, kernels loaded, in {t_start:.1f} s",
                  flush=True)
            for chunk in args.chunks:
                t, rows = timed(lambda c=chunk, e=ex: study(e, c))
                if rows != ref:
                    raise SystemExit("the cluster's rows differ from the in-process rows")
                ratios[chunk].append(t / t_in)
                print(f"round {r}: local:{args.workers}, chunk {chunk} "
                      f"({-(-args.runs // chunk)} tasks) {t:.1f} s, ratio {t / t_in:.3f}, rows "
                      "equal to in-process", flush=True)
            if r == args.rounds:
                t_probe_cluster = probe(ex, args.probe)
                peaks = ex.client.run(peak_rss_mib)
                print("peak resident memory of each worker: "
                      + ", ".join(f"{v:.0f} MiB" for v in peaks.values()), flush=True)
    t_probe_here = probe(here, args.probe)
    print(f"peak resident memory of this process (client and in-process runs): "
          f"{peak_rss_mib():.0f} MiB")
    for chunk, rs in ratios.items():
        med = statistics.median(rs)
        print(f"  chunk {chunk}: cluster / in-process, median of {len(rs)} rounds = {med:.3f} "
              f"(overhead {100 * (med - 1):+.1f} %; rounds {', '.join(f'{x:.3f}' for x in rs)})")
    per_task = (t_probe_cluster - t_probe_here) / args.probe
    print(f"per-task overhead ({args.probe} tasks of one 10-step run, {args.workers} workers in "
          f"parallel): {1000 * per_task:.2f} ms of wall time, {1000 * per_task * args.workers:.1f} "
          f"ms of one worker (cluster {t_probe_cluster:.2f} s, in-process {t_probe_here:.2f} s)")
    per_run = t_in / args.runs  # wall time per run with both cores, last in-process round
    for target in (0.05, 0.01):
        print(f"  a chunk of >= {per_task / (target * per_run):.0f} runs keeps the per-task "
              f"overhead under {100 * target:.0f} % of its flying time ({1000 * per_run:.2f} ms "
              "per run of wall time, in-process)")


STUDY = Path(__file__).resolve().parents[1] / "src" / "quadrobust" / "templates" / "study.toml"


def cli(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory(prefix="quadrobust-bench-") as tmp:
        times = {}
        for name, extra in (("A", []), ("B", ["--cluster", f"local:{args.workers}"])):
            cmd = [sys.executable, "-m", "quadrobust.cli", "montecarlo", "scenario1", "--study",
                   str(STUDY), "--runs", str(args.runs), *extra, "--out", str(Path(tmp) / name)]
            t, proc = timed(lambda c=cmd: subprocess.run(c, capture_output=True, text=True))
            if proc.returncode != 0:
                raise SystemExit(proc.stderr)
            times[name] = t
            print(f"{' '.join(cmd[3:])}: {t:.1f} s", flush=True)
        a, b = Path(tmp) / "A", Path(tmp) / "B"
        fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
        fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
        differ = [str(p) for p in fa if (a / p).read_bytes() != (b / p).read_bytes()]
        print(f"{len(fa)} files; same names: {fa == fb}; files that differ: {differ or 'none'}")
        print(f"cluster / in-process, end to end: {times['B'] / times['A']:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--controller", default="bsc")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunks", type=lambda s: [int(x) for x in s.split(",")],
                    default=[256, 1024])
    ap.add_argument("--probe", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cli", action="store_true")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, NumPy {np.__version__}; runs {args.runs}")
    cli(args) if args.cli else library(args)


if __name__ == "__main__":
    main()
