from collections.abc import Callable, Sequence
from typing import Any

class JSBSimStep:
    def __init__(
        self,
        setters: Sequence[Callable[[float], Any]],
        run: Callable[[], bool],
        getters: Sequence[Callable[[], float]],
        bank: Any,
        segments: Sequence[int],
        block_frames: int,
        empty: Callable[[int], Any],
    ) -> None: ...
    def step(self, command: list[float], frame: int) -> tuple[Any, ...] | None: ...
    def bind(
        self,
        n_frames: int,
        frames_per_step: int,
        frame_dt: float,
        measurement_cls: type,
        true_state_cls: type,
        plant_output_cls: type,
    ) -> None: ...
    def output_step(self, plant: Any, command: Any) -> Any: ...

SOURCE_SHA256: str
FILLED: tuple[tuple[str, tuple[str, ...]], ...]

def self_check() -> str | None: ...
