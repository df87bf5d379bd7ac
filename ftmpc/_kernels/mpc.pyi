from typing import Any

class DaqpStep:
    args: tuple[Any, ...]
    npar: int
    def __init__(self, args: tuple[Any, ...]) -> None: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def step(
        self,
        x_o: Any,
        nu_g: float,
        eps: float,
        fc: Any,
        state: Any,
        bounds: Any,
        backend: Any,
        t0: float,
    ) -> Any: ...

SOURCE_SHA256: str
