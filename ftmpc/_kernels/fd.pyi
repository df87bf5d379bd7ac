from typing import Any

class FDKernel:
    def __init__(
        self,
        reasons: tuple[Any, ...],
        pairs: tuple[tuple[int, ...], ...],
        attr_sigma: float,
        attr_partner_sigma: float,
    ) -> None: ...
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
            list[float],
            list[bool],
            tuple[Any, Any, Any, Any],
            list[int],
            list[float],
            list[float],
            list[float],
        ]
        | None
    ): ...
