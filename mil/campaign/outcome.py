"""What a worker hands back for one run: its KPIs or its error, and its own wall time."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Outcome:
    kpis: dict[str, Any] | None
    error: str | None
    wall_time: float  # s, the run's own time (from dispatch when the worker died or hung)
    elapsed: float = 0.0  # s, from sending the case to the worker to having its answer


def plain(value: Any, where: str = "kpis") -> Any:
    """The value as JSON-ready Python (numpy scalars to float/int/bool, tuples to lists).

    Non-finite floats are kept as they are (json writes them as NaN/Infinity and reads them back).
    """
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value)
    if isinstance(value, Mapping):
        return {str(k): plain(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    item = getattr(value, "item", None)  # numpy scalar
    if callable(item) and getattr(value, "shape", None) == ():
        return plain(item(), where)
    if hasattr(value, "value") and isinstance(value.value, str):  # a str Enum
        return value.value
    raise TypeError(f"{where}: {type(value).__name__} is not a KPI value (number, bool, str, list)")


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
