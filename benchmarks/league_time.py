"""How long the league takes on this machine: the default suite at the default gains, and the
tuned league (every controller tuned with the suite's [tuning] budget first), each in a fresh
process through the command line (so compilation from the disk cache and start-up are in the
figure, as a user meets them), and the time per controller and entry.

Run:  python benchmarks/league_time.py [--tuned] [--controllers all] [--out DIR]
Targets (issue: the league): default-gains league < 3 min, tuned league < 15 min.
Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _league(out: Path, extra: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "quadrobust.cli", "league", "--out", str(out),
                    "--overwrite", *extra], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tuned", action="store_true", help="also time the tuned league")
    ap.add_argument("--controllers", default="all")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="league-bench-"))
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    rows = [("default gains", _league(root / "default", ["--controllers", args.controllers]))]
    if args.tuned:
        tuned = root / "tuned"
        rows.append(("tuned (tuning included)", _league(
            tuned, ["--controllers", args.controllers, "--tuned"])))
        rows.append(("tuned, gains from the cache", _league(
            tuned, ["--controllers", args.controllers, "--tuned"])))
    summary = json.loads((root / "default" / "league.json").read_text())
    n_c, n_e = len(summary["controllers"]), len(summary["entries"])
    print(f"suite {summary['suite']['name']} v{summary['suite']['version']}: {n_c} controllers x "
          f"{n_e} entries")
    for what, sec in rows:
        print(f"  {what:30s} {sec:8.1f} s")
    print(f"  per controller and entry (default): {rows[0][1] / (n_c * n_e):.2f} s")


if __name__ == "__main__":
    main()
