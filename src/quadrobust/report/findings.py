"""Findings: each claim of the chapter (Sec. 5 and conclusion) checked against the metrics table.

Every sentence is generated from the numbers passed in: a claim is "supported" when it holds in
every scenario and variant where it is tested, "contradicted" when it holds in none, and
"depends on the variant" otherwise. Nothing here is fixed text that ignores the numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from quadrobust.report.metric_units import header

Row = dict[str, Any]


@dataclass
class Finding:
    claim: str
    source: str
    verdict: str  # "supported", "contradicted", "depends on the variant", "not testable"
    sentence: str
    details: list[str] = field(default_factory=list)


def _groups(rows: list[Row]) -> dict[tuple[str, str], dict[str, Row]]:
    out: dict[tuple[str, str], dict[str, Row]] = {}
    for r in rows:
        out.setdefault((r["scenario"], r["variant"]), {})[r["controller"]] = r
    return out


def _fmt(v: float) -> str:
    if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
        return "not settled" if math.isinf(v) else "n/a"
    return f"{v:.3g}"


def _check(rows: list[Row], claim: str, source: str, need: tuple[str, ...],
           test: Callable[[dict[str, Row]], tuple[bool, str]]) -> Finding:
    results = []
    for (scen, variant), ctrls in sorted(_groups(rows).items()):
        if not all(c in ctrls for c in need):
            continue
        ok, why = test(ctrls)
        results.append((scen, variant, ok, why))
    if not results:
        return Finding(claim, source, "not testable", f"Not testable: the runs lack {need}.")
    n_ok = sum(ok for *_, ok, _ in results)
    if n_ok == len(results):
        verdict = "supported"
    elif n_ok == 0:
        verdict = "contradicted"
    else:
        verdict = "depends on the variant"
    holds = [f"{s}/{v}" for s, v, ok, _ in results if ok]
    fails = [f"{s}/{v}" for s, v, ok, _ in results if not ok]
    sentence = f"{verdict.capitalize()}: holds in {n_ok} of {len(results)} scenario/variant cases"
    if holds and fails:
        sentence += f" (holds: {', '.join(holds)}; fails: {', '.join(fails)})"
    sentence += "."
    details = [f"{s}/{v}: {'holds' if ok else 'fails'}, {why}" for s, v, ok, why in results]
    return Finding(claim, source, verdict, sentence, details)


def _best_by(key: str, lower: bool = True) -> Callable[[dict[str, Row]], tuple[bool, str]]:
    def test(c: dict[str, Row]) -> tuple[bool, str]:
        vals = {k: c[k][key] for k in ("bsc", "smc", "pidsmc")}
        best = min(vals, key=vals.get) if lower else max(vals, key=vals.get)
        text = ", ".join(f"{k} {_fmt(v)}" for k, v in vals.items())
        return best == "pidsmc", f"{header(key)}: {text}"

    return test


def _listing(c: dict[str, Row], keys: tuple[str, ...] | list[str]) -> str:
    """'TV u_m [N]: bsc 4.12, smc 3.03e+04, pidsmc 6.92; ...' for the metrics `keys`."""
    return "; ".join(f"{header(k)}: " + ", ".join(f"{n} {_fmt(c[n][k])}"
                                                  for n in ("bsc", "smc", "pidsmc"))
                     for k in keys)


def _smoother(c: dict[str, Row]) -> tuple[bool, str]:
    keys = ("tv_u_m", "ci_u_m", "ci_u_phi", "ci_u_theta", "ci_u_psi")
    wins = [k for k in keys if c["pidsmc"][k] <= min(c["bsc"][k], c["smc"][k])]
    text = _listing(c, keys)
    return len(wins) == len(keys), f"PIDSMC lowest in {len(wins)}/{len(keys)} ({text})"


def _lower_amplitude(c: dict[str, Row]) -> tuple[bool, str]:
    keys = ("umax_u_m", "umax_u_phi", "umax_u_theta", "umax_u_psi")
    wins = [k for k in keys if c["pidsmc"][k] <= min(c["bsc"][k], c["smc"][k])]
    text = _listing(c, keys)
    return len(wins) == len(keys), f"PIDSMC lowest peak in {len(wins)}/{len(keys)} ({text})"


def _smc_slower(c: dict[str, Row]) -> tuple[bool, str]:
    keys = ("settling_time_start", "settling_time_steps", "recovery_time_disturbance")
    slower, tested = [], []
    for k in keys:
        v = {n: c[n][k] for n in ("bsc", "smc", "pidsmc")}
        if all(isinstance(x, float) and math.isnan(x) for x in v.values()):
            continue
        tested.append(k)
        if v["smc"] > max(v["bsc"], v["pidsmc"]):
            slower.append(k)
    text = _listing(c, tested)
    return bool(tested) and len(slower) > len(tested) / 2, \
        f"SMC slowest in {len(slower)}/{len(tested)} ({text})"


def _bsc_chatters(c: dict[str, Row]) -> tuple[bool, str]:
    """The chapter's premise: BsC chatters like SMC. Holds if BsC's chattering index of the
    torques is within a factor 10 of SMC's rather than of PIDSMC's."""
    keys = ("ci_u_phi", "ci_u_theta", "ci_u_psi")
    ratio_smc = [c["smc"][k] / max(c["bsc"][k], 1e-300) for k in keys]
    chatters = all(r < 10 for r in ratio_smc)
    text = _listing(c, keys)
    return chatters, f"SMC/BsC chattering-index ratios {', '.join(f'{r:.3g}' for r in ratio_smc)} ({text})"


def _pidsmc_no_offset(c: dict[str, Row]) -> tuple[bool, str]:
    e = {n: c[n]["mean_abs_ess_events"] for n in ("bsc", "smc", "pidsmc")}
    ok = e["pidsmc"] < 0.01 and e["pidsmc"] < e["bsc"]
    return ok, "mean |steady error| before each event [m]: " + ", ".join(
        f"{n} {_fmt(v)}" for n, v in e.items())


CLAIMS = [
    ("PIDSMC tracks better than BsC and SMC (whole run, 3-D position RMSE)",
     "Sec. 5.1 'PIDSMC outperforms BsC and SMC'; Sec. 5.2; conclusion", _best_by("rmse_pos")),
    ("PIDSMC tracks better in the transient phase (first 5 s)",
     "Sec. 5.2 'superior trajectory tracking performance during the transient ... phases'",
     _best_by("rmse_pos_transient")),
    ("PIDSMC tracks better in the steady phase (second half of the run)",
     "Sec. 5.2 '... and steady state phases'", _best_by("rmse_pos_steady")),
    ("PIDSMC has smoother inputs with minimal chattering (TV and chattering index of all inputs)",
     "Sec. 5.1 'smoother, lower-amplitude control inputs with minimal chattering'", _smoother),
    ("PIDSMC has lower-amplitude inputs (peak |u| of all four inputs)",
     "Sec. 5.1 'lower-amplitude control inputs'", _lower_amplitude),
    ("SMC responds more slowly during transitions (settling and recovery times)",
     "Sec. 5.1 'SMC responds more slowly during transitions'", _smc_slower),
    ("BsC's inputs chatter like SMC's (premise of 'PIDSMC mitigates chattering ... in SMC and BsC')",
     "Sec. 5.2; docs/model.md E39 notes BsC as written is continuous", _bsc_chatters),
    ("PIDSMC removes the steady-state error under constant disturbances",
     "Sec. 4 'eliminate steady-state error'; Sec. 5.1 'robustness'", _pidsmc_no_offset),
]


def findings(rows: list[Row]) -> list[Finding]:
    """Check every claim on the rows (one per scenario x controller x variant)."""
    usable = [r for r in rows if r.get("status", "ok") == "ok"
              and not r.get("disturbance_feedforward_oracle", False)]
    need = ("bsc", "smc", "pidsmc")
    out = [_check(usable, claim, source, need, test) for claim, source, test in CLAIMS]
    steady = [r for r in usable if r["scenario"].startswith("scenario1")]
    out[-1] = _check(steady, CLAIMS[-1][0], CLAIMS[-1][1], need, CLAIMS[-1][2])
    return out


def ranking(rows: list[Row], key: str = "rmse_pos") -> dict[tuple[str, str], list[str]]:
    """Controllers ordered by `key` (best first) for each (scenario, variant); a run that
    diverged ranks after every run that did not, whatever its metric (the metric of a run that
    stopped early covers only the time it flew)."""
    return {k: sorted(v, key=lambda n: (v[n].get("status", "ok") != "ok", v[n][key]))
            for k, v in _groups(rows).items()}
