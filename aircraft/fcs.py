"""The rest of the flight-control system, as JSBSim FCS components of the derived A320.

A real FCS holds the axes the pitch controller does not: here a wings-level roll-attitude
hold on the ailerons, the stock yaw damper on the rudder (made switchable) and an
optional autothrust (CAS hold on the throttles). They run inside JSBSim, every 0.01-s
frame, at no Python cost; the plant switches them with properties at start-up
(:class:`FcsConfig`, written by :class:`aircraft.jsbsim_plant.JSBSimPlant`). The pitch MPC
never sees them: to it they are part of the plant. Laws, gains and their derivation:
:class:`aircraft.parameters.RollHoldParams`, :data:`aircraft.parameters.STOCK_YAW_DAMPER`,
:class:`aircraft.parameters.AutothrustParams`.

A law's channel runs only while its switch is on (JSBSim's ``<channel execute=...>``, so
a law switched off costs nothing per frame), and inside it the law is gated by
``active = enable * (simulation/channel-dt > 0)``: during trim,
``run_ic`` and linearization (channel-dt = 0) its output is 0 and its integrator frozen,
so trims and linear models are those of the stock aircraft (the trim's own aileron and
throttle settle the point; the laws then act on deviations). Switched off, a law adds an
exact 0 (``x + 0``, ``1 * r``), so the model reproduces the previous one bit for bit.

The linear plant (:mod:`aircraft.linear_plant`) has no lateral axes and no thrust input:
there the lateral hold, yaw damper and autothrust are documented no-ops.

This module builds XML only; it does not import jsbsim.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from aircraft.parameters import STOCK_YAW_DAMPER, AutothrustParams, RollHoldParams

ROLL_ENABLE = "fcs/lateral-hold/enable"
"""1: the roll-attitude hold acts (default), 0: it adds nothing."""
ROLL_PHI_REF = "fcs/lateral-hold/phi-ref-rad"
"""Bank reference [rad] (0: wings level)."""
ROLL_CMD = "fcs/lateral-hold/aileron-cmd-norm"
"""The hold's normalized aileron command (added to ``fcs/aileron-cmd-norm``)."""
YAW_DAMPER_ENABLE = "fcs/yaw-damper/enable"
"""1: the stock yaw damper acts (default, as the stock A320), 0: no rudder feedback."""
AT_ENABLE = "fcs/autothrust/enable"
"""1: CAS hold on the throttles, 0 (default): throttles at their command (the trim)."""
AT_CAS_REF = "fcs/autothrust/cas-ref-kt"
"""CAS reference [kt] of the autothrust (the plant writes the trimmed CAS)."""

AILERON_DEG = "fcs/left-aileron-pos-deg"
"""Left aileron [deg]: the stock ``Clda`` reads only the left aileron (the right one is its
mirror), so this is the roll-effective aileron, positive rolling right."""
RUDDER_DEG = "fcs/rudder-pos-deg"
THROTTLE_POS = "fcs/throttle-pos-norm[0]"
BETA_RAD = "aero/beta-rad"

WRITTEN = (ROLL_ENABLE, ROLL_PHI_REF, YAW_DAMPER_ENABLE, AT_ENABLE, AT_CAS_REF)
"""Properties the plant writes (validated at start-up)."""
READ = (AILERON_DEG, RUDDER_DEG, THROTTLE_POS, BETA_RAD, ROLL_CMD)
"""Properties the plant records."""


@dataclass(frozen=True)
class FcsConfig:
    """Which FCS laws act in a run (JSBSim plant; no-ops on the linear plant).

    Attributes:
        lateral_hold: wings-level roll-attitude hold on the ailerons (default on).
        yaw_damper: the stock yaw damper on the rudder (default on, as the stock A320).
        autothrust: CAS hold on the throttles at the trimmed CAS (default off: the paper
            holds thrust at trim).
    """

    lateral_hold: bool = True
    yaw_damper: bool = True
    autothrust: bool = False

    def __post_init__(self) -> None:
        for name in ("lateral_hold", "yaw_damper", "autothrust"):
            v = getattr(self, name)
            if not isinstance(v, bool):
                raise ValueError(f"FcsConfig.{name} must be a bool, got {v!r}")

    def properties(self) -> dict[str, float]:
        """The switch properties and their values."""
        return {
            ROLL_ENABLE: float(self.lateral_hold),
            YAW_DAMPER_ENABLE: float(self.yaw_damper),
            AT_ENABLE: float(self.autothrust),
        }


@dataclass(frozen=True)
class FcsSpec:
    """Parameters of the laws built into the model."""

    roll: RollHoldParams = field(default_factory=RollHoldParams)
    autothrust: AutothrustParams = field(default_factory=AutothrustParams)


# --- XML helpers -------------------------------------------------------------------------
def _el(tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    e = ET.Element(tag, attrib)
    if text is not None:
        e.text = text
    return e


def _p(name: str) -> ET.Element:
    return _el("property", name)


def _v(x: float) -> ET.Element:
    return _el("value", repr(float(x)))


def _op(tag: str, *children: ET.Element) -> ET.Element:
    e = ET.Element(tag)
    e.extend(children)
    return e


def _clip(x: ET.Element, lo: ET.Element, hi: ET.Element) -> ET.Element:
    return _op("max", lo, _op("min", hi, x))


def _fn(name: str, body: ET.Element, output: str | None = None) -> ET.Element:
    comp = _el("fcs_function", name=name)
    ET.SubElement(comp, "function").append(body)
    if output is not None:
        comp.append(_el("output", output))
    return comp


def _active(enable: str) -> ET.Element:
    return _op("product", _p(enable), _op("gt", _p("simulation/channel-dt"), _v(0.0)))


def _gated_integral(base: str, rate: list[ET.Element], lo: ET.Element, hi: ET.Element) -> ET.Element:
    """``base/integral += product(rate) * dt``, clipped to ``[lo, hi]`` (anti-windup) and
    held at 0 while ``base/active`` is 0: the integrator of every PI law here."""
    return _fn(
        f"{base}/integral",
        _op(
            "product",
            _p(f"{base}/active"),
            _clip(
                _op("sum", _p(f"{base}/integral"), _op("product", *rate, _p("simulation/channel-dt"))),
                lo,
                hi,
            ),
        ),
    )


def defaults() -> list[ET.Element]:
    """Interface properties with their defaults (``<property value=...>`` in the FCS)."""
    on = FcsConfig()
    return [
        _el("property", ROLL_ENABLE, value=repr(float(on.lateral_hold))),
        _el("property", ROLL_PHI_REF, value="0"),
        _el("property", YAW_DAMPER_ENABLE, value=repr(float(on.yaw_damper))),
        _el("property", AT_ENABLE, value=repr(float(on.autothrust))),
        _el("property", AT_CAS_REF, value="0"),
    ]


def roll_hold_channel(p: RollHoldParams) -> ET.Element:
    """The roll-attitude hold (law and gains: :class:`RollHoldParams`)."""
    k_phi, k_p, k_i = p.gains
    base = "fcs/lateral-hold"
    ch = _el("channel", name="Lateral hold", execute=ROLL_ENABLE)
    ch.append(_fn(f"{base}/active", _active(ROLL_ENABLE)))
    ch.append(_fn(f"{base}/phi-err-rad", _op("difference", _p("attitude/phi-rad"), _p(ROLL_PHI_REF))))
    i_max = p.authority_norm / k_i
    # integral of the bank error [rad s]: frozen while inactive, clipped (anti-windup)
    ch.append(_gated_integral(base, [_p(f"{base}/phi-err-rad")], _v(-i_max), _v(i_max)))
    law = _op(
        "sum",
        _op("product", _v(-k_phi), _p(f"{base}/phi-err-rad")),
        _op("product", _v(-k_p), _p("velocities/p-rad_sec")),
        _op("product", _v(-k_i), _p(f"{base}/integral")),
    )
    ch.append(
        _fn(
            f"{base}/law",
            _op("product", _p(f"{base}/active"), _clip(law, _v(-p.authority_norm), _v(p.authority_norm))),
        )
    )
    act = _el("actuator", name=f"{base}/servo")
    act.append(_el("input", f"{base}/law"))
    act.append(_el("rate_limit", repr(float(p.rate_limit_norm_per_s))))
    act.append(_el("output", ROLL_CMD))
    ch.append(act)
    return ch


def yaw_damper_inputs() -> ET.Element:
    """``enable * r`` and ``enable * beta``: the stock yaw damper's inputs, made switchable."""
    ch = _el("channel", name="Yaw damper switch")
    for src, out in (
        ("velocities/r-rad_sec", "fcs/yaw-damper/r-rad_sec"),
        ("aero/beta-rad", "fcs/yaw-damper/beta-rad"),
    ):
        ch.append(_fn(out, _op("product", _p(YAW_DAMPER_ENABLE), _p(src))))
    return ch


def autothrust_channel(p: AutothrustParams) -> ET.Element:
    """CAS hold on both throttles (law and gains: :class:`AutothrustParams`).

    Writes ``fcs/throttle-pos-norm[i]`` (what the engines read; JSBSim copies the command
    into it before the channels run) as ``clip(cmd_i + active * delta, 0, 1)``.
    """
    k_v, k_i = p.gains
    base = "fcs/autothrust"
    cmd = "fcs/throttle-cmd-norm[0]"
    ch = _el("channel", name="Autothrust", execute=AT_ENABLE)
    ch.append(_fn(f"{base}/active", _active(AT_ENABLE)))
    ch.append(_fn(f"{base}/cas-err-raw-kt", _op("difference", _p(AT_CAS_REF), _p("velocities/vc-kts"))))
    # first-order filter of the error (gusts), frozen while inactive: f += dt/tau (e - f)
    ch.append(
        _fn(
            f"{base}/cas-err-kt",
            _op(
                "product",
                _p(f"{base}/active"),
                _op(
                    "sum",
                    _p(f"{base}/cas-err-kt"),
                    _op(
                        "product",
                        _v(1.0 / p.filter_tau_s),
                        _p("simulation/channel-dt"),
                        _op("difference", _p(f"{base}/cas-err-raw-kt"), _p(f"{base}/cas-err-kt")),
                    ),
                ),
            ),
        )
    )
    ch.append(_fn(f"{base}/prop", _op("product", _v(k_v), _p(f"{base}/cas-err-kt"))))
    # integral term [throttle], clipped to the throttle's range around the command
    ch.append(
        _gated_integral(
            base,
            [_v(k_i), _p(f"{base}/cas-err-kt")],
            _op("product", _v(-1.0), _p(cmd)),
            _op("difference", _v(1.0), _p(cmd)),
        )
    )
    ch.append(
        _fn(
            f"{base}/delta",
            _op("product", _p(f"{base}/active"), _op("sum", _p(f"{base}/prop"), _p(f"{base}/integral"))),
        )
    )
    for i in (0, 1):
        ch.append(
            _fn(
                f"{base}/throttle-{i}",
                _clip(_op("sum", _p(f"fcs/throttle-cmd-norm[{i}]"), _p(f"{base}/delta")), _v(0.0), _v(1.0)),
                output=f"fcs/throttle-pos-norm[{i}]",
            )
        )
    return ch


def install(fcs: ET.Element, spec: FcsSpec | None = None) -> None:
    """Insert the laws into the stock ``<flight_control>`` (after the pitch channels).

    The roll hold's command enters the stock ``Roll Trim Sum`` as a third input and the
    stock yaw damper's gains read the switched inputs; everything else is stock.
    """
    spec = spec or FcsSpec()
    channels = {ch.get("name"): ch for ch in fcs.findall("channel")}
    roll, yaw = channels.get("Roll"), channels.get("Yaw")
    if roll is None or yaw is None:
        raise RuntimeError("stock A320 lacks the Roll or Yaw channel")
    summer = next((c for c in roll if c.get("name") == "Roll Trim Sum"), None)
    if summer is None:
        raise RuntimeError("stock A320 Roll channel lacks 'Roll Trim Sum'")
    inputs = summer.findall("input")
    summer.insert(list(summer).index(inputs[-1]) + 1, _el("input", ROLL_CMD))
    damper = {c.get("name"): c for c in yaw}
    for name, src, new in (
        ("Yaw Damper Rate", "velocities/r-rad_sec", "fcs/yaw-damper/r-rad_sec"),
        ("Yaw Damper Beta", "aero/beta-rad", "fcs/yaw-damper/beta-rad"),
    ):
        comp = damper.get(name)
        inp = comp.find("input") if comp is not None else None
        gain = comp.find("gain") if comp is not None else None
        if inp is None or inp.text != src or gain is None:
            raise RuntimeError(f"stock A320 Yaw channel: {name!r} is not the expected gain on {src}")
        inp.text = new
    expected = STOCK_YAW_DAMPER
    got = tuple(float(damper[n].findtext("gain") or "nan") for n in ("Yaw Damper Rate", "Yaw Damper Beta"))
    if got != expected:
        raise RuntimeError(f"stock A320 yaw damper gains {got} differ from {expected}")
    index = list(fcs).index(roll)
    for offset, el in enumerate(defaults()):
        fcs.insert(offset, el)
    index += len(defaults())
    fcs.insert(index, roll_hold_channel(spec.roll))
    fcs.insert(index + 2, yaw_damper_inputs())  # after Roll, before Yaw
    fcs.insert(list(fcs).index(yaw) + 1, autothrust_channel(spec.autothrust))


__all__ = [
    "AILERON_DEG",
    "AT_CAS_REF",
    "AT_ENABLE",
    "BETA_RAD",
    "READ",
    "ROLL_CMD",
    "ROLL_ENABLE",
    "ROLL_PHI_REF",
    "RUDDER_DEG",
    "THROTTLE_POS",
    "WRITTEN",
    "YAW_DAMPER_ENABLE",
    "FcsConfig",
    "FcsSpec",
    "autothrust_channel",
    "defaults",
    "install",
    "roll_hold_channel",
    "yaw_damper_inputs",
]
