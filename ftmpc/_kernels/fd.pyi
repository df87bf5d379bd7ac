from typing import Any

import numpy as np
from numpy.typing import NDArray

class FDKernel:
    def __init__(
        self,
        reasons: tuple[Any, ...],
        pairs: tuple[tuple[int, ...], ...],
        attr_sigma: float,
        attr_partner_sigma: float,
    ) -> None: ...
    def update(
        self,
        det: Any,
        residual_deg: Any,
        supervised: Any,
        measured_deg: Any,
        command_deg: Any,
        saturated: Any,
        output: Any,
    ) -> Any: ...
    def step(
        self,
        det: Any,
        e_l: list[float],
        sup_l: list[bool],
        y_l: list[float] | None,
        u_l: list[float] | None,
        sat_l: list[bool] | None,
    ) -> (
        tuple[
            NDArray[np.float64],
            NDArray[np.bool_],
            tuple[Any, Any, Any, Any],
            NDArray[np.int_],
            bool,
            tuple[float, ...] | None,
            tuple[float, ...] | None,
            tuple[float, ...] | None,
        ]
        | None
    ): ...

def _pow2(x: float) -> float: ...

SOURCE_SHA256: str
