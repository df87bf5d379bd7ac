"""Build either plant from a PlantConfig (test helper)."""

from __future__ import annotations

from aircraft.jsbsim_plant import JSBSimPlant
from aircraft.linear_plant import LinearPlant
from aircraft.plant import Plant, PlantConfig

PLANT_KINDS = ("jsbsim", "linear")


def make(kind: str, config: PlantConfig, linear_model, **kw) -> Plant:  # type: ignore[no-untyped-def]
    if kind == "jsbsim":
        return JSBSimPlant(config, **kw)
    return LinearPlant(config, linear_model.continuous, linear_model.operating_point, **kw)
