"""Comparing a study's results.nc with the one its re-runs make: every variable and
coordinate, bit for bit (NaN padding included); the attributes (history holds a time) are
not compared but for the per-run status notes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.experiments.rerun.compare import Tally, require_regular, why
from quadrobust.experiments.rerun.report import Report


def _every(rerun: Any) -> int:
    every = rerun.run.get("export_every", 1)
    return every if isinstance(every, int) and not isinstance(every, bool) and every >= 1 else 1


def compare_dataset(path: Path, report: Report, done: list[Any]) -> None:
    import dataclasses

    import xarray as xr

    from quadrobust.experiments.rerun.study import variant_of
    from quadrobust.io.study_dataset import case_label, study_dataset

    what = path.name
    if any(r is None for r in done) or not done:
        report.unchecked(what, "not re-created: some run(s) could not be re-run")
        return
    try:
        require_regular(path)
        with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as ds:
            stored = ds.load()
    except Exception as exc:  # noqa: BLE001  (any unreadable file is reported)
        report.unchecked(what, f"unreadable ({why(exc)})")
        return
    cases = [str(c) for c in np.atleast_1d(stored["case"].values)] if "case" in stored else []
    ctrls = [str(c) for c in np.atleast_1d(stored["controller"].values)] \
        if "controller" in stored else []
    entries = []
    for r in done:
        res = r.result
        if _every(r) > 1:
            res = dataclasses.replace(res, data=res.data[::_every(r)])
        entries.append((variant_of(r), r.loaded.name, res.controller, res))

    def rank(e: tuple) -> tuple[int, int]:
        c = case_label(e[0], e[1])
        return (cases.index(c) if c in cases else len(cases),
                ctrls.index(e[2]) if e[2] in ctrls else len(ctrls))

    entries.sort(key=rank)
    fresh = study_dataset(entries, "")
    tally = Tally()
    compare_datasets(tally, stored, fresh)
    notes = {k: v for k, v in fresh.attrs.items() if k.startswith("run_status__")}
    tally.value({k: v for k, v in stored.attrs.items() if k.startswith("run_status__")}, notes,
                "attribute ")
    n = len(entries)
    if tally.differs:
        report.differs(what, f"re-created from the {n} re-runs: {tally.describe()}")
    else:
        report.same(what, f"re-created from the {n} re-runs: {tally.compared} values, bit for "
                    "bit")


def compare_datasets(tally: Tally, stored: Any, fresh: Any) -> None:
    """Every variable and coordinate of `fresh` against `stored`: names, dimensions, values."""
    for name in fresh.variables:
        if name not in stored.variables:
            tally.structure.append(f"variable {name}: missing")
            continue
        a, b = stored[name], fresh[name]
        if a.dims != b.dims or a.shape != b.shape:
            tally.structure.append(f"variable {name}: {dict(a.sizes)} stored, {dict(b.sizes)} "
                                   "re-run")
            continue
        va, vb = np.asarray(a.values), np.asarray(b.values)
        if vb.dtype.kind in "fiu" and va.dtype.kind in "fiu":
            tally.numbers(va, vb)
        else:
            tally.value([str(x) for x in va.ravel()], [str(x) for x in vb.ravel()], f"{name} ")
    extra = [str(n) for n in stored.variables if n not in fresh.variables]
    if extra:
        tally.structure.append("variable(s) not in the re-run: " + ", ".join(extra[:6]))
