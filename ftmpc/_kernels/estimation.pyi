from typing import Any

class EstimatorStep:
    args: tuple[Any, ...]
    def __init__(
        self,
        F: int,
        H: int,
        Dd: int,
        W: int,
        nf: int,
        kept: Any,
        trim_delta: Any,
        trim_long: Any,
        nz_g: float,
        kd: Any,
        tol: float,
        lower: Any,
        upper: Any,
        el_map: Any,
        ac_map: Any,
        ac_offset: Any,
        fw_psi: Any,
        fw_theta: Any,
        S: Any,
        C_nz: Any,
        gust_filter_mats: Any,
        gust_nz_row: Any,
        d_nz: int,
        state_cls: type,
        output_cls: type,
    ) -> None: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def step(self, state: Any, measurement: Any, last_command_deg: Any) -> tuple[Any, Any] | None: ...

SOURCE_SHA256: str
