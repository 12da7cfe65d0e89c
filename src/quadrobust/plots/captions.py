"""Captions of every figure kind, declared once, and the chapter's figure numbers.

A figure's file stem ends with its kind: `scenario1_states`, `scenario1_tuned_states` (the
tuned runs of scenario 1), `scenario2_smc_measured`, `distributions`, `sweep`, `entry_helix`.
`kind_of(stem)` finds the kind, `caption(kind, scenario_title, controllers)` writes the caption,
and `CHAPTER_FIGURE[(scenario, kind)]` is the chapter's figure the kind corresponds to ("Fig. 3").
Chapter figures: scenario 1 time responses Fig. 3, control inputs Fig. 4, 3-D trajectory Fig. 5;
scenario 2 the same as Figs. 6, 7, 8 (Figs. 1 and 2 are the sliding phase plane and the
saturation function: no run shows them).
"""

from __future__ import annotations

from quadrobust.plots.style import label

# kind -> caption template; {title}: the scenario's title, {controllers}: "BsC, SMC and PIDSMC".
CAPTIONS: dict[str, str] = {
    "states": "{title}: positions x, y, z [m] and attitude angles phi, theta, psi [rad] of "
              "{controllers} against time t [s]; the reference in black dash-dot, drawn on top, "
              "for x, y, z and psi; beside phi and theta the commanded angles phi_d, theta_d of "
              "each controller's outer loop (dotted, in its colour); solid grey verticals: "
              "disturbance onsets. A switching signal is drawn as its min-max envelope per time "
              "bin under the bin mean (the title names the controllers drawn so).",
    "inputs": "{title}: control inputs u_m [N] and u_phi, u_theta, u_psi [N m] of {controllers} "
              "against time t [s] over the whole run; a switching input as its min-max envelope "
              "per time bin (shaded) under its bin mean (the title names the controllers drawn "
              "so), the smooth inputs as lines on top; solid grey verticals: disturbance "
              "onsets.",
    "chattering": "{title}: chattering zoom: the inputs u_m [N] and u_phi, u_theta, u_psi "
                  "[N m] of {controllers} over 0.2 s from the first disturbance onset (or from "
                  "5 s), every sample as the zero-order hold applies it.",
    "trajectory3d": "{title}: 3-D trajectory (x, y, z [m]) of {controllers} against the "
                    "reference (black dash-dot, on top).",
    "errors": "{title}: tracking errors e = actual - reference (the sign of the metrics, "
              "docs/model.md §7) of {controllers} against time t [s]: e_x, e_y, e_z [m], "
              "e_psi [rad] (wrapped), and phi - phi_d, theta - theta_d [rad] against each "
              "controller's outer-loop commands; solid grey verticals: disturbance onsets.",
    "sliding": "{title}: the sliding variables of {controllers}, one axis per controller and "
               "channel: SMC's s = de + lambda e, PIDSMC's sigma = K_P e + K_I int e + K_D de "
               "(K_D dimensionless), both with e = q - r, and BsC's e1 = de + c1 e with the "
               "chapter's e = r - q (docs/model.md §0: the same offset shows with opposite "
               "signs), each in m/s for x, y, z and rad/s for phi, theta, psi.",
    "metrics": "{title}: key metrics of {controllers} over the whole run on linear axes from "
               "zero, the value on each bar: 3-D RMSE [m], yaw RMSE [rad], total variation of "
               "u_m [N], chattering index of u_phi [N m], energy of u_phi [(N m)^2 s], peak "
               "rotor speed [rad/s].",
    "rotors": "{title}: rotor speeds w1..w4 [rad/s] of {controllers} against time t [s]: applied "
              "(in the controller's style) and commanded (thin dark grey, where they differ); "
              "the rotor limits omega_min and omega_max (black dashed); shaded yellow: the "
              "command outside the limits; each column's title: the share of the run with any "
              "rotor's command infeasible.",
    "wind": "{title}: wind (air velocity, world frame) along the run [m/s]: total and "
            "mean plus gusts.",
    "turbulence_spectrum": "{title}: Welch estimate of the turbulence generator's output "
                           "[(m/s)^2/Hz] against the analytic spectrum, per component.",
    "measured": "{title}: true signals and what the controller measured (noise, bias, "
                "latency, hold), 1 s at mid-run, every sample ({controllers}).",
    "distributions": "Monte Carlo: distributions over the sampled plants of {controllers} "
                     "(completed runs; box: quartiles, whiskers 1.5 IQR).",
    "robustness_map": "Monte Carlo: the metric of every sampled plant of {controllers} over two "
                      "sampled parameters, one colour scale per controller; x: diverged.",
    "worst_runs": "Monte Carlo: position error norm [m] of the worst run of each of "
                  "{controllers} (largest 3-D RMSE), log axis.",
    "sweep": "Sweep of {controllers}: the metric over the swept parameters, one colour scale "
             "(colorbar) per controller; blank cells and x marks: diverged.",
    "places": "League: the place of {controllers} on every entry and overall (1 = best).",
    "entry": "League entry {title}: position error norm [m] of {controllers} against time [s] "
             "(the median over the entry's runs where it has several), log axis.",
    "sensitivity": "League: share of first places and range of places of {controllers} under "
                   "random weight vectors.",
    "convergence": "Tuning: the objective against evaluations ({controllers}).",
}

# (scenario name, kind) -> the chapter's figure it corresponds to
CHAPTER_FIGURE: dict[tuple[str, str], str] = {
    ("scenario1", "states"): "Fig. 3",
    ("scenario1", "inputs"): "Fig. 4",
    ("scenario1", "trajectory3d"): "Fig. 5",
    ("scenario2", "states"): "Fig. 6",
    ("scenario2", "inputs"): "Fig. 7",
    ("scenario2", "trajectory3d"): "Fig. 8",
}

# the variants whose figures are drawn apart from the baseline's, as stem infix -> caption note
VARIANT_NOTE: dict[str, str] = {
    "tuned": " Tuned runs: each controller at its shipped tuned gains (not the chapter's).",
    "rigid_body": " Real plant: rigid body, rotor limits enforced (thrust-to-weight 2), 20 ms "
                  "motors.",
}


def kind_of(stem: str) -> str:
    """The figure kind a file stem ends with ('scenario1_tuned_states' -> 'states'); '' when
    the stem ends with no known kind. The longest matching kind wins ('turbulence_spectrum'
    before a shorter one)."""
    for kind in sorted(CAPTIONS, key=len, reverse=True):
        if stem == kind or stem.endswith("_" + kind):
            return kind
    return "entry" if stem.startswith("entry_") else ""


def variant_of(stem: str) -> str:
    """'tuned' for a stem of the tuned runs ('scenario1_tuned_states'), 'rigid_body' for
    'scenario1_rigid_body_rotors', else ''."""
    kind = kind_of(stem)
    head = stem[: len(stem) - len(kind)] if kind and stem.endswith(kind) else stem
    return next((v for v in VARIANT_NOTE if f"_{v}_" in f"_{head}"), "")


def _join(controllers: list[str]) -> str:
    names = [label(c) for c in controllers]
    if len(names) <= 1:
        return "".join(names) or "the controllers"
    return ", ".join(names[:-1]) + " and " + names[-1]


def caption(kind: str, scenario_title: str, controllers: list[str], variant: str = "") -> str:
    """The caption of a figure of `kind`; `variant` 'tuned' adds that the runs are tuned.
    An unknown kind gets a plain caption naming the title and the controllers."""
    template = CAPTIONS.get(kind, "{title}: {controllers}.")
    text = template.format(title=scenario_title, controllers=_join(controllers))
    return text + VARIANT_NOTE.get(variant, "")


def chapter_figure(scenario: str, kind: str, variant: str = "") -> str:
    """'Fig. 5' where the figure corresponds to one of the chapter's (baseline runs only)."""
    if variant:
        return ""
    return CHAPTER_FIGURE.get((scenario, kind), "")
