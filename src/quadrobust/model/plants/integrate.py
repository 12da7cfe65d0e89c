"""One explicit Runge-Kutta integrator for any plant derivative (Butcher tableau a, b).

`explicit_rk` (the sub-steps of `rk_stages`, then the update) is inlined into each plant's
`advance` with the plant's derivative and its post-step projection as compile-time arguments,
so a plant is its derivative and nothing else.
The derivative's signature is ``derivative(y, w_cmd, u_applied, varpi, wind, d, p, out)`` (y
the stage state, wind the air velocity held over the period as a 3-tuple, d the stage's
disturbance, out the slope), the projection's ``finish(y, p)``.
"""

from __future__ import annotations

from numba import njit

from quadrobust.model.parts import HELD

H = HELD.at
N_DIST = 6


def rk_work_size(n_state: int, n_stage: int) -> int:
    """Scratch entries explicit_rk needs: the stage state, the disturbance, S slopes."""
    return n_state + N_DIST + n_state * n_stage


@njit(cache=True, error_model="numpy", inline="always")
def rk_stages(derivative, n, state, held, p, dstages, k, sub, h, tableau, work):
    """The stage slopes of sub-step `sub` of the tableau into the slopes of `work` (layout:
    rk_work_size), from state[0:n], inputs held (ZOH); the stage disturbances of control step k
    are dstages[k, sub * S + s] * dist_scale (the scenario compiler evaluated them at the stage
    times). `held` and `tableau` as model/parts.py."""
    n_stage = tableau.shape[1]
    w_cmd = held[H.w_cmd : H.w_cmd + 4]
    u_applied = held[H.u : H.u + 4]
    varpi = held[H.varpi]
    wind = (held[H.wind], held[H.wind + 1], held[H.wind + 2])
    stage = work[0:n]
    d = work[n : n + N_DIST]
    slopes = work[n + N_DIST : n + N_DIST + n * n_stage]
    for s in range(n_stage):
        for i in range(n):  # Y_s = y + h sum_r a_sr k_r
            acc = state[i]
            for r in range(s):
                acc += h * tableau[s, r] * slopes[n * r + i]
            stage[i] = acc
        for j in range(N_DIST):
            d[j] = dstages[k, sub * n_stage + s, j] * held[H.dist_scale + j]
        derivative(stage, w_cmd, u_applied, varpi, wind, d, p, slopes[n * s : n * (s + 1)])


@njit(cache=True, error_model="numpy", inline="always")
def explicit_rk(derivative, finish, n, state, held, p, dstages, k, substeps, h, tableau, work):
    """`substeps` steps of size h of the tableau over state[0:n] (rk_stages, then the update
    and the plant's projection)."""
    n_stage = tableau.shape[1]
    slopes = work[n + N_DIST : n + N_DIST + n * n_stage]
    for sub in range(substeps):
        rk_stages(derivative, n, state, held, p, dstages, k, sub, h, tableau, work)
        for i in range(n):  # y + h sum_s b_s k_s
            inc = 0.0
            for s in range(n_stage):
                inc += tableau[n_stage, s] * slopes[n * s + i]
            state[i] += h * inc
        finish(state, p)
