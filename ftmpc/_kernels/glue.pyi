from typing import Any

N_COLUMNS: int
SOURCE_SHA256: str

def sequential(fst: Any, cusum_check: bool, mean_check: bool) -> tuple[Any, ...]: ...
def telemetry(
    row: dict[str, Any],
    cols: tuple[str, ...],
    step: Any,
    est: Any,
    fd: Any,
    modes: Any,
    bounds_l: list[Any],
    seq: tuple[Any, ...],
) -> dict[str, Any]: ...
