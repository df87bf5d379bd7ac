from typing import Any

class QuietStep:
    args: tuple[Any, ...]
    def __init__(
        self,
        reconfigures: bool,
        window: bool,
        n_window: int,
        fd_cls: type,
        monitoring: Any,
        surface_cls: type,
        state_cls: type,
        decision_cls: type,
        all_monitoring: tuple[Any, ...],
        no_surface: Any,
    ) -> None: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def step(
        self, state: Any, t: float, fd_output: Any, measured_delta_deg: Any, previous: Any
    ) -> tuple[Any, Any] | None: ...

SOURCE_SHA256: str
