"""Derive the four-elevator A320 (``aircraft/A320-split``) from the A320 in the jsbsim wheel.

Run ``python -m aircraft.build_model`` after changing :mod:`aircraft.parameters`; the
output is committed, and ``tests/test_aircraft_model.py`` checks that it is up to date.
This module reads XML only: it does not import jsbsim (it finds the stock file through
:func:`aircraft.paths.stock_a320_xml`).

What changes against the stock model (everything else is the stock A320):

* Pitch channel: the single elevator becomes four surfaces ``li, ri, lo, ro``. Each has a
  command ``fcs/elevator-<s>/cmd-deg`` [deg] (absolute deflection, written by the plant
  wrapper), to which the trim and stock elevator inputs add
  ``(fcs/pitch-trim-cmd-norm + fcs/elevator-cmd-norm) * TRIM_SCALE_DEG`` so that JSBSim's
  trim (which drives ``pitch-trim-cmd-norm``) and ``FGLinearization`` (which perturbs
  ``elevator-cmd-norm``) move all four surfaces together.
* Actuators: third-order (:class:`aircraft.parameters.ActuatorParams`), integrated by the
  exact zero-order-hold map at the 0.01-s frame, whose matrices are written into the XML
  as numbers. The *position state* is clipped: first by the rate limit
  (``|delta_k+1 - delta_k| <= rate * dt``), then by the travel available now,
  ``[fcs/elevator-<s>/lower-deg, fcs/elevator-<s>/upper-deg]`` (written by the plant to
  inject stuck and stall-load faults). When the position is clipped at a bound, velocity
  and acceleration are set to zero (the surface rests against the stop); the next frame
  restarts from rest, so a surface commanded back inside leaves the bound at once.
  While integration is suspended (trim, ``run_ic``; ``simulation/channel-dt`` = 0) the
  position follows the command within travel and velocity/acceleration are zero.
* Aerodynamics: the stock ``CLDe``, ``CmDe`` and ``CDde`` split over the surfaces by
  :data:`aircraft.parameters.GEOMETRY` shares (four equal deflections give the stock
  totals), plus a rolling moment ``-y_i * (lift of surface i)`` from left/right asymmetry.
* The rest of the FCS (:mod:`aircraft.fcs`): a wings-level roll-attitude hold added to the
  stock aileron command, the stock yaw damper made switchable, and an optional autothrust
  (CAS hold) on the throttles, each switched by a property at start-up.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET

from aircraft.fcs import install as install_fcs
from aircraft.parameters import (
    FRAME_DT_S,
    STOCK_CD_DE,
    STOCK_CL_DE,
    STOCK_CM_DE,
    SURFACES,
    AircraftSpec,
)
from aircraft.paths import MODEL_NAME, model_xml_path, stock_a320_xml

TRIM_SCALE_DEG = 20.0
"""Deflection [deg] per unit of ``pitch-trim-cmd-norm`` / ``elevator-cmd-norm`` (our choice)."""

_DEG = math.pi / 180.0


def _el(tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    e = ET.Element(tag, attrib)
    if text is not None:
        e.text = text
    return e


def _prop(name: str) -> ET.Element:
    return _el("property", name)


def _val(x: float) -> ET.Element:
    return _el("value", repr(float(x)))


def _op(tag: str, *children: ET.Element) -> ET.Element:
    e = ET.Element(tag)
    e.extend(children)
    return e


def _fcs_function(name: str, body: ET.Element, output: str | None = None) -> ET.Element:
    comp = _el("fcs_function", name=name)
    fn = ET.SubElement(comp, "function")
    fn.append(body)
    if output is not None:
        comp.append(_el("output", output))
    return comp


def _clip(x: ET.Element, lo: ET.Element, hi: ET.Element) -> ET.Element:
    return _op("max", lo, _op("min", hi, x))


def _surface_channel(surface: str, spec: AircraftSpec) -> ET.Element:
    """The actuator of one surface as a JSBSim channel (see the module docstring)."""
    p = spec.actuators[surface]
    phi, gam = p.discrete(FRAME_DT_S)
    base = f"fcs/elevator-{surface}"
    pos, vel, acc = f"{base}/pos-deg", f"{base}/rate-dps", f"{base}/acc-dps2"
    lo, hi = f"{base}/lower-deg", f"{base}/upper-deg"
    step = p.rate_limit_dps * FRAME_DT_S
    trimming = _op("eq", _prop("simulation/channel-dt"), _val(0.0))

    ch = _el("channel", name=f"Elevator {surface}")
    ch.append(
        _fcs_function(
            f"{base}/u-deg",
            _op(
                "sum",
                _prop(f"{base}/cmd-deg"),
                _op(
                    "product",
                    _op("sum", _prop("fcs/pitch-trim-cmd-norm"), _prop("fcs/elevator-cmd-norm")),
                    _val(TRIM_SCALE_DEG),
                ),
            ),
        )
    )
    u = f"{base}/u-deg"
    # Unclipped next state, exact ZOH: n = Phi x + Gamma u (reads the previous x).
    for row, name in enumerate(("n-pos", "n-rate", "n-acc")):
        terms = [
            _op("product", _val(phi[row, col]), _prop(state))
            for col, state in enumerate((pos, vel, acc))
            if phi[row, col] != 0.0
        ]
        terms.append(_op("product", _val(gam[row, 0]), _prop(u)))
        ch.append(_fcs_function(f"{base}/{name}", _op("sum", *terms)))
    # Rate limit on the position increment, then the travel available now.
    ch.append(
        _fcs_function(
            f"{base}/p-rate",
            _clip(
                _prop(f"{base}/n-pos"),
                _op("difference", _prop(pos), _val(step)),
                _op("sum", _prop(pos), _val(step)),
            ),
        )
    )
    ch.append(
        _fcs_function(
            f"{base}/at-stop",
            _op(
                "or",
                _op("le", _prop(f"{base}/p-rate"), _prop(lo)),
                _op("ge", _prop(f"{base}/p-rate"), _prop(hi)),
            ),
        )
    )
    ch.append(
        _fcs_function(
            f"{base}/pos",
            _op(
                "ifthen",
                trimming,
                _clip(_prop(u), _prop(lo), _prop(hi)),
                _clip(_prop(f"{base}/p-rate"), _prop(lo), _prop(hi)),
            ),
            output=pos,
        )
    )
    rate = p.rate_limit_dps
    ch.append(
        _fcs_function(
            f"{base}/rate",
            _op(
                "ifthen",
                _op("or", trimming, _op("eq", _prop(f"{base}/at-stop"), _val(1.0))),
                _val(0.0),
                _clip(_prop(f"{base}/n-rate"), _val(-rate), _val(rate)),
            ),
            output=vel,
        )
    )
    ch.append(
        _fcs_function(
            f"{base}/acc",
            _op(
                "ifthen",
                _op("or", trimming, _op("eq", _prop(f"{base}/at-stop"), _val(1.0))),
                _val(0.0),
                _prop(f"{base}/n-acc"),
            ),
            output=acc,
        )
    )
    ch.append(
        _fcs_function(
            f"{base}/pos-rad-fn",
            _op("product", _prop(pos), _val(_DEG)),
            output=f"{base}/pos-rad",
        )
    )
    return ch


def _collective_channel(spec: AircraftSpec) -> ET.Element:
    """Share-weighted collective deflection, published as the stock ``fcs/elevator-pos-rad``."""
    ch = _el("channel", name="Elevator collective")
    terms = [
        _op("product", _val(spec.geometry[s].share), _prop(f"fcs/elevator-{s}/pos-rad")) for s in SURFACES
    ]
    ch.append(_fcs_function("fcs/elevator-collective-rad", _op("sum", *terms), output="fcs/elevator-pos-rad"))
    return ch


def _aero_function(name: str, description: str, factors: list[ET.Element]) -> ET.Element:
    fn = _el("function", name=name)
    fn.append(_el("description", description))
    fn.append(_op("product", *factors))
    return fn


def _qs(*extra: str) -> list[ET.Element]:
    return [_prop("aero/qbar-psf"), _prop("metrics/Sw-sqft"), *(_prop(e) for e in extra)]


def build(spec: AircraftSpec | None = None) -> ET.Element:
    """The derived aircraft's XML root (pure function of ``spec`` and the stock file)."""
    spec = spec or AircraftSpec()
    tree = ET.parse(stock_a320_xml())
    root = tree.getroot()
    root.set("name", MODEL_NAME)
    header = root.find("fileheader")
    if header is not None:
        header.append(
            _el(
                "note",
                "Derived by ftmpc (aircraft/build_model.py) from the jsbsim 1.3.3 A320: four "
                "split elevators li, ri, lo, ro with third-order actuators, rate and travel "
                "limits, fault-settable travel, per-surface aerodynamics. Do not edit by "
                "hand: regenerate with `python -m aircraft.build_model`.",
            )
        )

    fcs = root.find("flight_control")
    if fcs is None:
        raise RuntimeError("stock A320 has no <flight_control>")
    for ch in list(fcs.findall("channel")):
        if ch.get("name") == "Pitch":
            index = list(fcs).index(ch)
            fcs.remove(ch)
            break
    else:
        raise RuntimeError("stock A320 has no Pitch channel")
    # Interface properties with defaults (NOTES-jsbsim: <property value=...> in the model).
    defaults = []
    for s in SURFACES:
        p = spec.actuators[s]
        defaults += [
            _el("property", f"fcs/elevator-{s}/cmd-deg", value="0"),
            _el("property", f"fcs/elevator-{s}/lower-deg", value=repr(p.min_deg)),
            _el("property", f"fcs/elevator-{s}/upper-deg", value=repr(p.max_deg)),
            _el("property", f"fcs/elevator-{s}/pos-deg", value="0"),
            _el("property", f"fcs/elevator-{s}/rate-dps", value="0"),
            _el("property", f"fcs/elevator-{s}/acc-dps2", value="0"),
        ]
    for offset, el in enumerate(defaults):
        fcs.insert(offset, el)
    index += len(defaults)
    for offset, s in enumerate(SURFACES):
        fcs.insert(index + offset, _surface_channel(s, spec))
    fcs.insert(index + len(SURFACES), _collective_channel(spec))
    install_fcs(fcs)

    aero = root.find("aerodynamics")
    if aero is None:
        raise RuntimeError("stock A320 has no <aerodynamics>")
    replaced = {"aero/coefficient/CLDe", "aero/coefficient/CmDe", "aero/coefficient/CDde"}
    axes = {a.get("name"): a for a in aero.findall("axis")}
    for axis in axes.values():
        for fn in list(axis.findall("function")):
            if fn.get("name") in replaced:
                axis.remove(fn)
                replaced.discard(fn.get("name") or "")
    if replaced:
        raise RuntimeError(f"stock A320 lacks {sorted(replaced)}")
    for s in SURFACES:
        g = spec.geometry[s]
        rad = f"fcs/elevator-{s}/pos-rad"
        axes["LIFT"].append(
            _aero_function(
                f"aero/coefficient/CLDe-{s}",
                f"Lift due to elevator {s}",
                [*_qs(rad), _val(STOCK_CL_DE * g.share)],
            )
        )
        axes["PITCH"].append(
            _aero_function(
                f"aero/coefficient/CmDe-{s}",
                f"Pitching moment due to elevator {s}",
                [*_qs("metrics/cbarw-ft", rad), _val(STOCK_CM_DE * g.share)],
            )
        )
        drag = _aero_function(
            f"aero/coefficient/CDde-{s}", f"Drag due to |elevator {s}|", [*_qs(), _val(STOCK_CD_DE * g.share)]
        )
        product = drag.find("product")
        assert product is not None
        product.insert(2, _op("abs", _prop(rad)))
        axes["DRAG"].append(drag)
        # Rolling moment [lbf ft] of the surface's lift at station y (positive right):
        # an upward force on the right tail plane rolls the aircraft left (negative).
        axes["ROLL"].append(
            _aero_function(
                f"aero/coefficient/Clde-{s}",
                f"Rolling moment due to elevator {s}",
                [*_qs(rad), _val(-STOCK_CL_DE * g.share * g.y_ft)],
            )
        )
    ET.indent(tree, space="  ")
    return root


def render(spec: AircraftSpec | None = None) -> str:
    """The derived aircraft XML as text."""
    root = build(spec)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the derived model to ``aircraft/A320-split/A320-split.xml``."""
    del argv
    out = model_xml_path()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render())
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["TRIM_SCALE_DEG", "build", "main", "render"]
