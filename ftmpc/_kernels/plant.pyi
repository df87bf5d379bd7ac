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
