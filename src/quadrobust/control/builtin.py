"""The built-in controllers: gains schemas, default gains files, packing, registration."""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, Field, create_model, field_validator, model_validator

from quadrobust.config import StrictModel, merge, read_toml, validate
from quadrobust.control import chapter as ch
from quadrobust.control.cascade import SWITCH_NAMES, filter_discretise
from quadrobust.control.contract import Controller, Tunable, register_controller
from quadrobust.control.tunables import channel_tunables, reaching_floor
from quadrobust.errors import ConfigError
from quadrobust.model import layout as L
from quadrobust.scenario.pieces import Piece, check_order, piece_list

GAINS_DIR = Path(str(resources.files("quadrobust.control") / "gains"))


class ControllerHeader(StrictModel):
    name: str


class Cascade(StrictModel):
    command_filter: bool = True
    omega_f: float = Field(50.0, gt=0.0)
    zeta_f: float = Field(1.0, gt=0.0)
    disturbance_feedforward: bool = False


def _invertible(value: float) -> float:
    if not np.isfinite(1.0 / value):
        raise ValueError(f"{value!r} is too small: the kernels multiply by its reciprocal, "
                         "which must be finite")
    return value


Divisor = Annotated[float, Field(gt=0.0), AfterValidator(_invertible)]  # a gain divided by


class BscChannel(StrictModel):
    c1: float = Field(gt=0.0)
    c2: float = Field(gt=0.0)


class SmcChannel(StrictModel):
    lam: float = Field(gt=0.0)
    K: float = Field(gt=0.0)
    k: float = Field(0.0, ge=0.0)
    phi: Divisor = 0.05


class PidsmcChannel(StrictModel):
    K_P: float = Field(gt=0.0)
    K_I: float = Field(gt=0.0)
    K_D: Divisor
    eta: float = Field(gt=0.0)
    zeta: Divisor


def per_channel(name: str, channel: type) -> type:
    """A gains model with one `channel` table for each of x, y, z, phi, theta, psi."""
    return create_model(name, __base__=StrictModel, **{c: (channel, ...) for c in L.CHANNELS})


class SmcOptions(StrictModel):
    reaching_law: Literal["constant_rate", "constant_plus_proportional"] = "constant_rate"
    switching: Literal["sign", "sat", "tanh"] = "sign"


class PidsmcOptions(StrictModel):
    switching: Literal["sign", "sat", "tanh"] = "tanh"
    antiwindup: bool = True


class BscGains(StrictModel):
    controller: ControllerHeader
    gains: per_channel("BscChannels", BscChannel)  # type: ignore[valid-type]
    cascade: Cascade = Cascade()


class SmcGains(StrictModel):
    controller: ControllerHeader
    options: SmcOptions = SmcOptions()
    gains: per_channel("SmcChannels", SmcChannel)  # type: ignore[valid-type]
    cascade: Cascade = Cascade()

    @model_validator(mode="after")
    def _reaching(self) -> SmcGains:
        if self.options.reaching_law == "constant_rate":
            for c in L.CHANNELS:
                if getattr(self.gains, c).k != 0.0:
                    raise ValueError(f"gains.{c}.k must be 0 with reaching_law = 'constant_rate' "
                                     "(Eq. 35); use 'constant_plus_proportional' (Eq. 36)")
        return self


class PidsmcGains(StrictModel):
    controller: ControllerHeader
    options: PidsmcOptions = PidsmcOptions()
    gains: per_channel("PidsmcChannels", PidsmcChannel)  # type: ignore[valid-type]
    cascade: Cascade = Cascade()


class OpenLoopInputs(StrictModel):
    u_m: list[Piece]
    u_phi: list[Piece]
    u_theta: list[Piece]
    u_psi: list[Piece]

    _pre = field_validator("u_m", "u_phi", "u_theta", "u_psi", mode="before")(piece_list)
    _order = field_validator("u_m", "u_phi", "u_theta", "u_psi")(lambda v: check_order(v))


class OpenLoopGains(StrictModel):
    controller: ControllerHeader
    inputs: OpenLoopInputs


def gains_loader(name: str, model: type) -> Any:
    """(path | None) -> validated gains: the defaults, with a user's file merged over them."""

    def load(path: str | None = None) -> Any:
        default_path = GAINS_DIR / f"{name}.toml"
        data = read_toml(default_path)
        source = str(default_path)
        if path is not None:
            user = read_toml(path)
            source = str(path)
            got = user.get("controller", {}).get("name") if isinstance(user.get("controller"),
                                                                        dict) else None
            if got is not None and got != name:
                raise ConfigError(source, f"this gains file is for controller '{got}', not "
                                  f"'{name}'", key="controller.name")
            data = merge(data, user)
        return validate(model, data, source)

    return load


def _pack_cascade(switch: str, cascade: Cascade, antiwindup: bool,
                  channels: Any, names: tuple[str, ...], derived: tuple[str, ...]) -> np.ndarray:
    """The gains vector of chapter.py; `derived` names the law's entries after its gains:
    "1/X" is the reciprocal of gain X (the kernels multiply instead of dividing)."""
    g = np.zeros(ch.N_GAINS)
    g[ch.G.switch] = SWITCH_NAMES.index(switch)
    g[ch.G.filter] = 1.0 if cascade.command_filter else 0.0
    g[ch.G.omega_f] = cascade.omega_f
    g[ch.G.zeta_f] = cascade.zeta_f
    g[ch.G.feedforward] = 1.0 if cascade.disturbance_feedforward else 0.0
    g[ch.G.antiwindup] = 1.0 if antiwindup else 0.0
    for j, c in enumerate(L.CHANNELS):
        block = getattr(channels, c)
        off = ch.G.size + ch.GAINS_PER_CHANNEL * j
        for i, n in enumerate(names):
            g[off + i] = getattr(block, n)
        for i, n in enumerate(derived):  # finite: the field is a Divisor
            g[off + len(names) + i] = 1.0 / getattr(block, n.removeprefix("1/"))
    return g


def cascade_memory(law: Any) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """memory_from_packed of a cascade law: the cascade's memory and then the law's, zeros but
    for the command filter's discrete-time coefficients over the control period of t (the
    step reads them; computed here once by the kernels' own compiled function)."""
    def memory(g: np.ndarray, t: np.ndarray) -> np.ndarray:
        mem = np.zeros(ch.memory_size(law))
        dt = float(t[1] - t[0]) if t.size > 1 else 1.0
        filter_discretise(float(g[ch.G.omega_f]), float(g[ch.G.zeta_f]), dt,
                             mem[ch.M.fd : ch.M.fd + 6])
        return mem
    return memory


def cascade_controller(name: str, title: str, law: Any, gains_model: type, default_gains: Any,
                       options: Callable[[Any], tuple[str, bool]],
                       load_gains: Callable[[str | None], Any] | None = None,
                       tunable: tuple[Tunable, ...] = ()) -> Controller:
    """A Controller for a law of the cascade (control/chapter.py): `law` is its module (or any
    object) with GAIN_NAMES, DERIVED_NAMES, MEMORY and the compiled `step`; the gains model has
    `gains` (one table per channel), `cascade` (Cascade); options(gains) -> (switching function
    name, anti-windup on). A plugin's law registers through this as the built-in ones do."""
    if len(law.GAIN_NAMES) + len(law.DERIVED_NAMES) > ch.GAINS_PER_CHANNEL:
        raise ValueError(f"controller '{name}': {len(law.GAIN_NAMES) + len(law.DERIVED_NAMES)} "
                         f"gains per channel, more than the cascade's {ch.GAINS_PER_CHANNEL}")

    def pack(gm: Any) -> np.ndarray:
        switch, antiwindup = options(gm)
        return _pack_cascade(switch, gm.cascade, antiwindup, gm.gains, law.GAIN_NAMES,
                             law.DERIVED_NAMES)

    return Controller(
        name=name, title=title, step=law.step, gains_model=gains_model,
        default_gains=default_gains, pack=pack,
        init_memory=lambda gm, t: cascade_memory(law)(pack(gm), t),
        memory_from_packed=cascade_memory(law),
        diagnostics=getattr(law, "DIAGNOSTICS", ch.DIAGNOSTICS),
        load_gains=load_gains, oracle=lambda gm: gm.cascade.disturbance_feedforward,
        tunable=tunable, step_lanes=getattr(law, "step_lanes", None),
        lane_group=getattr(law, "lane_group", None),
    )


def _register() -> None:
    from quadrobust.control import bsc, openloop, pidsmc, smc

    specs = [
        ("bsc", "Backstepping (spec §3.2)", BscGains, bsc, lambda gm: ("sign", True),
         channel_tunables(("c1", "c2"))),
        ("smc", "Classical sliding mode (spec §3.3)", SmcGains, smc,
         lambda gm: (gm.options.switching, True),
         channel_tunables(("lam", "K"), {"K": reaching_floor(1.05)})),
        ("pidsmc", "PID sliding mode (spec §3.4)", PidsmcGains, pidsmc,
         lambda gm: (gm.options.switching, gm.options.antiwindup),
         channel_tunables(("K_P", "K_I", "eta", "zeta"), {"eta": reaching_floor(1.05, "K_D")})),
    ]
    for name, title, model, law, opts, tunable in specs:
        load = gains_loader(name, model)
        register_controller(cascade_controller(name, title, law, model, load(None), opts, load,
                                               tunable))
    load = gains_loader("openloop", OpenLoopGains)
    register_controller(Controller(
        name="openloop", title="Open loop: inputs as functions of time", step=openloop.step,
        gains_model=OpenLoopGains, default_gains=load(None), pack=lambda gm: np.zeros(1),
        init_memory=openloop.memory, diagnostics=(), load_gains=load,
        step_lanes=openloop.step_lanes, schedule_columns=openloop.COLUMNS,
    ))


_register()

from quadrobust.control import baselines  # noqa: E402, F401  (registers the baselines)
