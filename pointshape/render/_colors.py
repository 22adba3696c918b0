"""Colours for renders: by finger (station), by segment label, by height."""

from __future__ import annotations

import numpy as np

from pointshape.errors import InputError

#: Thumb (station 1) red and index (station 2) blue, as in the paper's Fig. 13.
THUMB_RGB = (0.86, 0.12, 0.10)
INDEX_RGB = (0.10, 0.28, 0.86)
#: Grey for outliers (label -1) and for points without a colour.
OUTLIER_RGB = (0.62, 0.62, 0.62)
#: Neutral colour of ``color_by="none"``.
NEUTRAL_RGB = (0.20, 0.36, 0.52)

#: Qualitative palette for segment labels 0, 1, 2, ... (Okabe-Ito, colour-blind safe,
#: then Tableau 10 for more labels); label k gets ``LABEL_PALETTE[k % len]``.
LABEL_PALETTE = np.array(
    [
        (0.902, 0.624, 0.000),  # orange
        (0.337, 0.706, 0.914),  # sky blue
        (0.000, 0.620, 0.451),  # bluish green
        (0.800, 0.475, 0.655),  # reddish purple
        (0.835, 0.369, 0.000),  # vermillion
        (0.000, 0.447, 0.698),  # blue
        (0.941, 0.894, 0.259),  # yellow
        (0.549, 0.337, 0.294),  # brown (Tableau)
        (0.498, 0.498, 0.000),  # olive
        (0.090, 0.745, 0.812),  # cyan
        (0.580, 0.404, 0.741),  # purple
        (0.200, 0.200, 0.200),  # near black
    ]
)

#: Further stations (3, 4, ...) cycle through these after thumb and index.
_STATION_EXTRA = LABEL_PALETTE[[2, 0, 3, 6, 8, 10]]


def _int_array(values: np.typing.ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(values)
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 1:
        raise InputError(
            f"Expected {name} of shape (n_points,) or (n_points, 1), got shape {arr.shape}"
        )
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise InputError(f"Expected integer {name}, got non-integer values")
    elif arr.dtype.kind not in "iub":
        raise InputError(f"Expected integer {name}, got dtype {arr.dtype}")
    return arr.astype(np.int64)


def colors_by_station(station: np.typing.ArrayLike) -> np.ndarray:
    """Colour each point by the tracker station that recorded it.

    Station 1 (thumb) is red, station 2 (index) blue, as in the paper's Fig. 13;
    stations 3, 4, ... get further distinct colours; anything below 1 is grey.

    Parameters
    ----------
    station : array-like of int, shape (n_points,) or (n_points, 1)

    Returns
    -------
    colors : ndarray, shape (n_points, 3)
        RGB in [0, 1].
    """
    st = _int_array(station, "station")
    out = np.tile(np.asarray(OUTLIER_RGB), (st.size, 1))
    out[st == 1] = THUMB_RGB
    out[st == 2] = INDEX_RGB
    extra = st >= 3
    out[extra] = _STATION_EXTRA[(st[extra] - 3) % len(_STATION_EXTRA)]
    return out


def colors_by_label(labels: np.typing.ArrayLike) -> np.ndarray:
    """Colour each point by its segment label with a fixed qualitative palette.

    Parameters
    ----------
    labels : array-like of int, shape (n_points,) or (n_points, 1)
        Segment index per point; -1 (any negative value) marks an outlier.

    Returns
    -------
    colors : ndarray, shape (n_points, 3)
        RGB in [0, 1]; label ``k >= 0`` gets ``LABEL_PALETTE[k % 12]``, outliers grey.
    """
    lab = _int_array(labels, "labels")
    out = np.tile(np.asarray(OUTLIER_RGB), (lab.size, 1))
    ok = lab >= 0
    out[ok] = LABEL_PALETTE[lab[ok] % len(LABEL_PALETTE)]
    return out


def colors_by_height(points: np.typing.ArrayLike, axis: int = 2) -> np.ndarray:
    """Colour each point by its coordinate along ``axis`` (viridis, low = dark blue).

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
    axis : int
        0, 1 or 2 (default z, the world's up axis).

    Returns
    -------
    colors : ndarray, shape (n_points, 3)
    """
    from matplotlib import colormaps

    from pointshape.cloud import check_points

    pts = check_points(points, min_points=0)
    if axis not in (0, 1, 2):
        raise InputError(f"axis must be 0, 1 or 2, got {axis}")
    if pts.shape[0] == 0:
        return np.zeros((0, 3))
    h = pts[:, axis]
    lo, hi = np.percentile(h, [1.0, 99.0])
    t = np.clip((h - lo) / (hi - lo), 0.0, 1.0) if hi > lo else np.full(h.shape, 0.5)
    return colormaps["viridis"](t)[:, :3]


#: The colourings :func:`colors_for` knows.
COLOR_BY = ("auto", "station", "label", "height", "colors", "none")


def resolve_color_by(color_by: str, attributes: dict[str, np.ndarray]) -> str:
    """``auto``: station, else label, else the cloud's own colours, else height."""
    if color_by != "auto":
        return color_by
    return next((k for k in ("station", "label", "colors") if k in attributes), "height")


def rgb_unit(colors: np.typing.ArrayLike) -> np.ndarray:
    """Colours as floats in [0, 1] (uint8 or 0..255 floats are scaled)."""
    c = np.asarray(colors)
    scaled = c.astype(np.float64)
    if c.dtype == np.uint8 or (scaled.size and scaled.max() > 1.0):
        scaled = scaled / 255.0
    return np.clip(scaled, 0.0, 1.0)


def colors_for(
    color_by: str, points: np.typing.ArrayLike, attributes: dict[str, np.ndarray] | None = None
) -> np.ndarray:
    """Colours of a cloud by one of :data:`COLOR_BY`, from its points and attributes.

    Parameters
    ----------
    color_by : {"auto", "station", "label", "height", "colors", "none"}
        ``station``, ``label`` and ``colors`` read the per-point attribute of that name;
        ``auto`` picks the first of those the cloud has, else ``height``.
    points : array-like, shape (n_points, 3)
    attributes : dict of str to ndarray, optional
        Per-point attributes (as :func:`pointshape.cloud.attributes_of` returns them).

    Returns
    -------
    colors : ndarray, shape (n_points, 3)
    """
    attributes = attributes or {}
    n = np.asarray(points).shape[0]
    color_by = resolve_color_by(color_by, attributes)
    if color_by in ("station", "label", "colors"):
        if color_by not in attributes:
            have = ", ".join(sorted(attributes)) or "none"
            raise InputError(
                f"color_by {color_by!r} needs the per-point attribute {color_by!r}; "
                f"the cloud has: {have}"
            )
        if color_by == "colors":
            return rgb_unit(attributes["colors"])
        fn = colors_by_station if color_by == "station" else colors_by_label
        return fn(attributes[color_by])
    if color_by == "height":
        return colors_by_height(points)
    if color_by == "none":
        return np.tile(np.asarray(NEUTRAL_RGB), (n, 1))
    raise InputError(f"unknown color_by {color_by!r}; expected one of {', '.join(COLOR_BY)}")
