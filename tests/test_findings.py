"""The report's findings follow the numbers: constructed metrics tables flip the verdicts."""

from __future__ import annotations

import copy

from quadrobust.report.findings import findings, ranking

BASE = {
    "status": "ok", "rmse_pos": 0.3, "rmse_pos_transient": 0.4, "rmse_pos_steady": 0.1,
    "tv_u_m": 10.0, "ci_u_m": 0.01, "ci_u_phi": 0.01, "ci_u_theta": 0.01, "ci_u_psi": 0.01,
    "umax_u_m": 8.0, "umax_u_phi": 0.3, "umax_u_theta": 0.3, "umax_u_psi": 0.3,
    "settling_time_start": 3.0, "settling_time_steps": 1.0, "recovery_time_disturbance": 2.0,
    "mean_abs_ess_events": 0.2,
}


def table(overrides: dict[str, dict[str, float]], scenario="scenario1", variant="baseline"):
    rows = []
    for c in ("bsc", "smc", "pidsmc"):
        r = copy.deepcopy(BASE)
        r.update(scenario=scenario, variant=variant, controller=c, **overrides.get(c, {}))
        rows.append(r)
    return rows


def verdicts(rows):
    return {f.claim.split(" (")[0]: f.verdict for f in findings(rows)}


def test_tracking_claim_follows_rmse():
    good = table({"pidsmc": {"rmse_pos": 0.1}})
    bad = table({"bsc": {"rmse_pos": 0.05}})
    key = "PIDSMC tracks better than BsC and SMC"
    assert verdicts(good)[key] == "supported"
    assert verdicts(bad)[key] == "contradicted"
    mixed = good + table({"bsc": {"rmse_pos": 0.05}}, variant="other")
    assert verdicts(mixed)[key] == "depends on the variant"
    f = next(f for f in findings(mixed) if f.claim.startswith(key))
    assert "scenario1/other" in f.sentence and "0.05" in " ".join(f.details)


def test_smoothness_and_chattering_claims_follow_the_indices():
    smooth = {k: 0.001 for k in ("tv_u_m", "ci_u_m", "ci_u_phi", "ci_u_theta", "ci_u_psi")}
    rows = table({"pidsmc": smooth, "smc": {"ci_u_phi": 1.0, "ci_u_theta": 1.0, "ci_u_psi": 1.0}})
    v = verdicts(rows)
    assert v["PIDSMC has smoother inputs with minimal chattering"] == "supported"
    assert v["BsC's inputs chatter like SMC's"] == "contradicted"  # SMC 100x BsC
    rows2 = table({"smc": {"ci_u_phi": 0.02, "ci_u_theta": 0.02, "ci_u_psi": 0.02}})
    assert verdicts(rows2)["BsC's inputs chatter like SMC's"] == "supported"


def test_smc_slower_claim_and_offset_claim():
    slow = table({"smc": {"settling_time_start": 9.0, "recovery_time_disturbance": 9.0}})
    assert verdicts(slow)["SMC responds more slowly during transitions"] == "supported"
    fast = table({"smc": {"settling_time_start": 0.5, "settling_time_steps": 0.1,
                          "recovery_time_disturbance": 0.1}})
    assert verdicts(fast)["SMC responds more slowly during transitions"] == "contradicted"
    off = table({"pidsmc": {"mean_abs_ess_events": 0.001}})
    assert verdicts(off)["PIDSMC removes the steady-state error under constant disturbances"] \
        == "supported"
    assert verdicts(table({}))[
        "PIDSMC removes the steady-state error under constant disturbances"] == "contradicted"


def test_diverged_and_oracle_runs_are_left_out_and_ranking():
    rows = table({"pidsmc": {"rmse_pos": 0.01, "status": "diverged: x"}})
    assert verdicts(rows)["PIDSMC tracks better than BsC and SMC"] == "not testable"
    rows = table({"smc": {"rmse_pos": 0.2}, "pidsmc": {"rmse_pos": 0.25}})
    assert ranking(rows)[("scenario1", "baseline")] == ["smc", "pidsmc", "bsc"]
    # a run that diverged early has a small RMSE over the little it flew: it ranks last
    rows = table({"smc": {"rmse_pos": 0.01, "status": "diverged: tilt"}, "pidsmc": {"rmse_pos": 0.25}})
    assert ranking(rows)[("scenario1", "baseline")] == ["pidsmc", "bsc", "smc"]
