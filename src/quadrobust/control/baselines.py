"""The field's standard baselines (issue: the controllers a reviewer asks for): gains schemas,
packing and registration of cascaded PID (pid.py), SE(3) (se3.py), super-twisting SMC
(stsmc.py), ADRC (adrc.py) and LQR (lqr.py). Default gains follow one rule: the chapter's
nominal closed-loop poles, a double pole at -2 rad/s for position and -10 rad/s for attitude
(docs/controllers.md derives each law's numbers)."""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from quadrobust.config import StrictModel
from quadrobust.control import adrc, lqr, pid, se3, stsmc
from quadrobust.control.builtin import (
    Cascade,
    ControllerHeader,
    cascade_controller,
    gains_loader,
    per_channel,
)
from quadrobust.control.contract import Controller, Tunable, register_controller
from quadrobust.control.tunables import channel_tunables
from quadrobust.errors import ConfigError

Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
Triple = Annotated[list[Positive], Field(min_length=3, max_length=3)]
TripleOrZero = Annotated[list[NonNegative], Field(min_length=3, max_length=3)]


# -- super-twisting -------------------------------------------------------------------------
class StsmcChannel(StrictModel):
    lam: Positive
    k1: Positive
    k2: Positive
    L: NonNegative = 0.0  # the bound on |dd/dt| the gains are made for (0: not stated)

    @model_validator(mode="after")
    def _levant(self) -> StsmcChannel:
        """Levant's sufficient condition (1998) for the stated bound L."""
        if self.L > 0.0:
            if not self.k2 > self.L:
                raise ValueError(f"k2 = {self.k2:g} must exceed L = {self.L:g} (Levant's "
                                 "condition k2 > L)")
            need = 4.0 * self.L * (self.k2 + self.L) / (self.k2 - self.L)
            if self.k1 * self.k1 < need:
                raise ValueError(f"k1 = {self.k1:g} is below sqrt(4 L (k2 + L) / (k2 - L)) = "
                                 f"{math.sqrt(need):.4g} (Levant's condition for L = {self.L:g})")
        return self


class StsmcOptions(StrictModel):
    antiwindup: bool = True


class StsmcGains(StrictModel):
    controller: ControllerHeader
    options: StsmcOptions = StsmcOptions()
    gains: per_channel("StsmcChannels", StsmcChannel)  # type: ignore[valid-type]
    cascade: Cascade = Cascade()


# -- ADRC ---------------------------------------------------------------------------------
class AdrcChannel(StrictModel):
    omega_c: Positive  # controller bandwidth (rad/s)
    omega_o: Positive  # observer bandwidth (rad/s)


class AdrcGains(StrictModel):
    controller: ControllerHeader
    options: StsmcOptions = StsmcOptions()  # antiwindup: freeze z3 while the limits are hit
    gains: per_channel("AdrcChannels", AdrcChannel)  # type: ignore[valid-type]
    cascade: Cascade = Cascade()


# -- SE(3) --------------------------------------------------------------------------------
class Se3Table(StrictModel):
    k_x: Triple  # position gains per unit mass (1/s^2), x, y, z
    k_v: Triple  # velocity gains per unit mass (1/s)
    k_R: Triple  # attitude gains per unit inertia (1/s^2), body x, y, z
    k_W: Triple  # rate gains per unit inertia (1/s)


class Se3Gains(StrictModel):
    controller: ControllerHeader
    gains: Se3Table


# -- cascaded PID -------------------------------------------------------------------------
class PidLoop(StrictModel):
    p: Triple


class PidFull(StrictModel):
    p: Triple
    i: TripleOrZero
    d: TripleOrZero
    i_max: Positive  # bound on the integral term I * int (m/s^2 or rad/s^2)


class PidOptions(StrictModel):
    tilt_max_deg: float = Field(60.0, gt=0.0, lt=90.0)
    antiwindup: bool = True


class PidGains(StrictModel):
    controller: ControllerHeader
    options: PidOptions = PidOptions()
    position: PidLoop
    velocity: PidFull
    attitude: PidLoop
    rate: PidFull


# -- LQR ----------------------------------------------------------------------------------
Bandwidth = Annotated[float, Field(ge=1e-3, le=1e4)]  # rad/s: where the Riccati solve is sound


class LqrDesign(StrictModel):
    omega_position: Bandwidth = 2.0
    omega_attitude: Bandwidth = 10.0
    omega_yaw: Bandwidth = 10.0


class LqrGains(StrictModel):
    controller: ControllerHeader
    design: LqrDesign = LqrDesign()
    K: list[Annotated[list[float], Field(min_length=12, max_length=12)]] | None = Field(
        None, min_length=4, max_length=4)

    @model_validator(mode="after")
    def _finite(self) -> LqrGains:
        if self.K is not None and not np.all(np.isfinite(np.array(self.K, dtype=float))):
            raise ValueError("K must hold finite numbers")
        if self.K is not None and "design" in self.model_fields_set:
            raise ValueError("give either K (a gain designed elsewhere) or [design] (the "
                             "bandwidths of the rule), not both")
        return self


def _pack_se3(gm: Se3Gains) -> np.ndarray:
    g = np.zeros(se3.GAINS.size)
    for key in ("k_x", "k_v", "k_R", "k_W"):
        g[se3.GAINS.span(key)] = getattr(gm.gains, key)
    return g


def _pack_pid(gm: PidGains) -> np.ndarray:
    g = np.zeros(pid.GAINS.size)
    for key, values in (("pos_p", gm.position.p), ("vel_p", gm.velocity.p),
                        ("vel_i", gm.velocity.i), ("vel_d", gm.velocity.d),
                        ("att_p", gm.attitude.p), ("rate_p", gm.rate.p),
                        ("rate_i", gm.rate.i), ("rate_d", gm.rate.d)):
        g[pid.GAINS.span(key)] = values
    g[pid.G.vel_i_max] = gm.velocity.i_max
    g[pid.G.rate_i_max] = gm.rate.i_max
    g[pid.G.tilt_max] = math.radians(gm.options.tilt_max_deg)
    g[pid.G.antiwindup] = 1.0 if gm.options.antiwindup else 0.0
    return g


def _pack_lqr(gm: LqrGains) -> np.ndarray:
    """Without a vehicle only an explicit K packs: the rule's gain is designed for the nominal
    vehicle (pack_for)."""
    if gm.K is None:
        raise ConfigError("lqr", "the LQR gain is designed from the nominal vehicle: pack it with "
                          "pack_for(gains, nominal), or give K")
    return np.ascontiguousarray(np.array(gm.K, dtype=np.float64).ravel())


def _design_lqr(gm: LqrGains, nominal: np.ndarray) -> np.ndarray:
    if gm.K is not None:
        k = np.array(gm.K, dtype=np.float64)
    else:
        d = gm.design
        try:
            k = lqr.design_gain(nominal, d.omega_position, d.omega_attitude, d.omega_yaw)
        except (ValueError, TypeError, np.linalg.LinAlgError, ArithmeticError) as exc:
            # TypeError: python-control's ControlArgument
            raise ConfigError("lqr gains, key 'design'", f"no LQR gain for omega_position = "
                              f"{d.omega_position:g}, omega_attitude = {d.omega_attitude:g}, "
                              f"omega_yaw = {d.omega_yaw:g} rad/s on this vehicle "
                              f"({type(exc).__name__}: {exc})") from None
        if not np.all(np.isfinite(k)):
            raise ConfigError("lqr gains, key 'design'", "the LQR gain is not finite for these "
                              "bandwidths on this vehicle")
    return np.ascontiguousarray(k.ravel())


def _triple_tunables(table: str, keys: tuple[str, ...], groups: dict[str, tuple[int, ...]]
                     ) -> tuple[Tunable, ...]:
    """Tunables of 3-vectors: each key once per group of its entries (e.g. xy = 0, 1)."""
    return tuple(Tunable(f"{g}.{k}" if table == "gains" else f"{g}.{table}.{k}",
                         tuple((table, k, i) for i in idx))
                 for k in keys for g, idx in groups.items())


# Levant's condition is joint in k1 and k2; the box k2 >= 2 L, k1 >= sqrt(12 L) lies inside it
# ((k2 + L)/(k2 - L) <= 3 there), so every candidate the tuner draws in it is admissible
LEVANT_BOX = {"k2": (lambda block, d: 2.0 * block.L, "k2 >= 2 L: inside Levant's condition"),
              "k1": (lambda block, d: math.sqrt(12.0 * block.L),
                     "k1 >= sqrt(12 L): inside Levant's condition for k2 >= 2 L")}
XY_Z = {"xy": (0, 1), "z": (2,)}
RP_YAW = {"attitude": (0, 1), "psi": (2,)}


def _register() -> None:
    def zeros(size: int) -> Any:
        return lambda gains, t: np.zeros(size)

    for name, title, law, model, tunable in (
        ("stsmc", "Super-twisting sliding mode (Levant 1993)", stsmc, StsmcGains,
         channel_tunables(("lam", "k1", "k2"), LEVANT_BOX)),
        ("adrc", "ADRC with a linear extended state observer (Gao 2003)", adrc, AdrcGains,
         channel_tunables(("omega_c", "omega_o"))),
    ):
        load = gains_loader(name, model)
        register_controller(cascade_controller(
            name, title, law, model, load(None), lambda gm: ("sign", gm.options.antiwindup),
            load, tunable))
    load = gains_loader("se3", Se3Gains)
    register_controller(Controller(
        name="se3", title="Geometric tracking on SE(3) (Lee, Leok, McClamroch 2010)",
        step=se3.step, step_lanes=se3.step_lanes, gains_model=Se3Gains,
        default_gains=load(None), pack=_pack_se3,
        init_memory=zeros(se3.MEMORY.size), memory_from_packed=zeros(se3.MEMORY.size),
        diagnostics=se3.DIAGNOSTICS, load_gains=load,
        tunable=(_triple_tunables("gains", ("k_x", "k_v"), XY_Z)
                 + _triple_tunables("gains", ("k_R", "k_W"), RP_YAW))))
    load = gains_loader("pid", PidGains)
    register_controller(Controller(
        name="pid", title="Cascaded PID as PX4 flies it (position P, velocity PID, attitude P, "
        "rate PID)", step=pid.step, step_lanes=pid.step_lanes, gains_model=PidGains,
        default_gains=load(None),
        pack=_pack_pid, init_memory=zeros(pid.MEMORY.size),
        memory_from_packed=zeros(pid.MEMORY.size), diagnostics=pid.DIAGNOSTICS, load_gains=load,
        tunable=(_triple_tunables("position", ("p",), XY_Z)
                 + _triple_tunables("velocity", ("p", "i"), XY_Z)
                 + _triple_tunables("attitude", ("p",), RP_YAW)
                 + _triple_tunables("rate", ("p", "i"), RP_YAW))))
    load = gains_loader("lqr", LqrGains)
    register_controller(Controller(
        name="lqr", title="LQR about hover (python-control, quadrobust's linearisation)",
        step=lqr.step, step_lanes=lqr.step_lanes, gains_model=LqrGains,
        default_gains=load(None),
        pack=_pack_lqr, design=_design_lqr,
        init_memory=zeros(1), memory_from_packed=zeros(1), diagnostics=lqr.DIAGNOSTICS,
        load_gains=load,
        tunable=tuple(Tunable(f"design.{k}", (("design", k),))
                      for k in ("omega_position", "omega_attitude", "omega_yaw"))))


_register()
