"""Length units. Everything inside pointshape is in metres."""

from __future__ import annotations

from typing import Literal

from pointshape.errors import ConfigError

Unit = Literal["in", "cm", "mm", "m"]

#: Factor that turns a length in the unit into metres.
METRES_PER_UNIT: dict[str, float] = {"in": 0.0254, "cm": 0.01, "mm": 0.001, "m": 1.0}


def metres_per_unit(unit: str) -> float:
    """Return the factor that converts ``unit`` to metres.

    Raises
    ------
    ConfigError
        If ``unit`` is not one of ``in``, ``cm``, ``mm``, ``m``.
    """
    try:
        return METRES_PER_UNIT[unit]
    except KeyError:
        raise ConfigError(
            f"unknown length unit {unit!r}: expected one of {', '.join(METRES_PER_UNIT)}"
        ) from None
