"""Size limits on inputs, refused up front with a message naming the limit and how to raise it.

Each limit has a default and an environment variable that overrides it, read at the
moment of the check (so a test, a batch worker or a shell can raise it)::

    POINTSHAPE_MAX_CLOUD_POINTS=20000000 pointshape run pipelines/cloud_shape.yaml --input big.ply

The defaults keep one run under a few gigabytes of memory and minutes of time on a
laptop; see docs/hardening.md for what each costs. A limit of ``0`` turns it off.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from pointshape.errors import ConfigError, DataFormatError


@dataclass(frozen=True)
class Limit:
    """One size limit: its default, the variable that overrides it and what it counts."""

    name: str
    default: int
    env: str
    what: str


#: Every limit, by name. Others use :func:`check` or :func:`value` with these names.
LIMITS: dict[str, Limit] = {
    lim.name: lim
    for lim in (
        Limit("image_pixels", 25_000_000, "POINTSHAPE_MAX_IMAGE_PIXELS", "pixels per image"),
        Limit(
            "tracker_records", 2_000_000, "POINTSHAPE_MAX_TRACKER_RECORDS", "records per recording"
        ),
        Limit("cloud_points", 5_000_000, "POINTSHAPE_MAX_CLOUD_POINTS", "points per cloud file"),
        Limit("voxels", 30_000_000, "POINTSHAPE_MAX_VOXELS", "voxels per occupancy grid"),
        Limit("model_bytes", 64 << 20, "POINTSHAPE_MAX_MODEL_BYTES", "bytes per model array"),
    )
}

#: Nesting depth of a YAML document (not configurable: no config needs more than ~10).
MAX_YAML_DEPTH = 100
#: Nodes a YAML document may reach through aliases (``*ref``), counted with repeats.
MAX_YAML_ALIAS_NODES = 10_000


def value(name: str) -> int:
    """The limit ``name`` now (its variable if set, else its default); 0 means no limit."""
    lim = LIMITS[name]
    raw = os.environ.get(lim.env)
    if raw is None or not raw.strip():
        return lim.default
    try:
        n = int(raw.strip().replace("_", ""))
    except ValueError:
        raise ConfigError(f"{lim.env}={raw!r}: expected a whole number of {lim.what}") from None
    if n < 0:
        raise ConfigError(f"{lim.env}={raw!r}: expected 0 (no limit) or a positive number")
    return n


def check(name: str, count: int, what: str, path: str | Path | None = None) -> None:
    """Raise :class:`DataFormatError` if ``count`` exceeds the limit ``name``.

    Parameters
    ----------
    name : str
        Key of :data:`LIMITS`.
    count : int
        The size of the input (pixels, points, voxels, bytes).
    what : str
        What holds that many, for the message (``"the image 10000 x 10000"``).
    path : path-like, optional
        The file concerned.
    """
    limit = value(name)
    if limit and count > limit:
        lim = LIMITS[name]
        raise DataFormatError(
            f"{what} has {count:,} {lim.what.split(' per ')[0]}, more than the limit of "
            f"{limit:,} {lim.what}; raise it with the environment variable {lim.env}=N "
            "(0 turns it off)",
            path=path,
        )
