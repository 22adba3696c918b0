"""Image files: reading with clear errors, atomic writing, stereo pairs, disparity maps.

OpenCV's ``cv2.imread`` returns ``None`` both for a missing file and for a file
it cannot decode (and fails on non-ASCII paths); the readers here read the bytes
themselves and decode with ``cv2.imdecode``, so each case raises a
:class:`~pointshape.errors.DataFormatError` that names the file and says what was
expected. Arrays follow OpenCV: ``(height, width)`` for grey, ``(height, width, 3)``
BGR for colour, ``uint8`` unless the file holds more bits.

Disparity maps (ground truth) are read by suffix from a small table: PNG/PGM
(8 or 16 bit, ``0`` = unknown, divided by ``scale``), ``.npy``/``.npz`` and
``.pfm`` (float, ``inf``/``nan`` = unknown). Unknown pixels come back as NaN.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np

from pointshape import limits
from pointshape.errors import DataFormatError, InputError
from pointshape.io._native import native_output_captured
from pointshape.io.outdir import atomic_write_bytes

ImageMode = Literal["color", "gray", "unchanged"]

#: Suffixes OpenCV decodes and encodes in every build we support.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pnm")


def _cv2():
    import cv2  # imported lazily: the CLI must start fast

    return cv2


def _read_bytes(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DataFormatError(f"{what} not found", path=path) from None
    except IsADirectoryError:
        raise DataFormatError(f"expected an {what} file, got a folder", path=path) from None
    except OSError as exc:
        raise DataFormatError(f"cannot read {what} ({exc.strerror or exc})", path=path) from None


def image_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from an image file's header without decoding it, or None if unknown.

    Pillow reads only the header (lazily) for every format OpenCV decodes here.
    """
    import io

    from PIL import Image, UnidentifiedImageError

    Image.MAX_IMAGE_PIXELS = None  # our own limit below, with our own message
    try:
        with Image.open(io.BytesIO(data)) as im:
            return int(im.size[0]), int(im.size[1])
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, EOFError):
        return None


def check_image_size(data: bytes, path: Path) -> None:
    """Refuse an image with more pixels than the ``image_pixels`` limit, before decoding it."""
    size = image_size(data)
    if size is not None:
        w, h = size
        limits.check("image_pixels", w * h, f"the image ({w} x {h})", path=path)


def read_image(path: str | Path, mode: ImageMode = "color") -> np.ndarray:
    """Read an image file.

    Parameters
    ----------
    path : path-like
        PNG, JPEG, BMP, TIFF or PNM file.
    mode : {"color", "gray", "unchanged"}
        ``"color"``: 8-bit BGR, shape (h, w, 3); ``"gray"``: 8-bit, shape (h, w);
        ``"unchanged"``: as stored (bit depth and channels kept).

    Returns
    -------
    image : ndarray, shape (h, w) or (h, w, c)

    Raises
    ------
    DataFormatError
        If the file is missing, unreadable, empty or not a decodable image.
    """
    cv2 = _cv2()
    path = Path(path)
    flags = {
        "color": cv2.IMREAD_COLOR,
        "gray": cv2.IMREAD_GRAYSCALE,
        "unchanged": cv2.IMREAD_UNCHANGED,
    }
    if mode not in flags:
        raise InputError(f"mode must be one of {sorted(flags)}, got {mode!r}")
    data = _read_bytes(path, "image")
    if not data:
        raise DataFormatError("image file is empty (0 bytes)", path=path)
    check_image_size(data, path)
    with native_output_captured() as chatter:  # libpng prints "libpng error: ..." itself
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags[mode])
    if image is None or image.size == 0:
        reason = next((ln for ln in chatter if "error" in ln.lower()), "")
        raise DataFormatError(
            f"cannot decode as an image ({len(data)} bytes"
            + (f"; {reason[:120]}" if reason else "")
            + f"); expected one of {', '.join(IMAGE_SUFFIXES)}",
            path=path,
        )
    return image


def _check_writable(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim not in (2, 3) or image.size == 0:
        raise InputError(f"Expected an image of shape (h, w) or (h, w, c), got shape {image.shape}")
    if image.dtype not in (np.uint8, np.uint16):
        raise InputError(f"Expected a uint8 or uint16 image, got dtype {image.dtype}")
    return image


def encode_image(image: np.ndarray, suffix: str = ".png", compression: int | None = None) -> bytes:
    """Encode an image (grey or BGR, uint8 or uint16) with OpenCV; the one image encoder.

    Parameters
    ----------
    image : ndarray, shape (h, w) or (h, w, 3)
    suffix : str
        Format, e.g. ``".png"``.
    compression : int, optional
        PNG compression level 0..9 (OpenCV's default when None). Same pixels and level give
        the same bytes.

    Returns
    -------
    data : bytes
    """
    cv2 = _cv2()
    image = _check_writable(image)
    params = [] if compression is None else [cv2.IMWRITE_PNG_COMPRESSION, int(compression)]
    ok, buf = cv2.imencode(suffix, np.ascontiguousarray(image), params)
    if not ok:  # pragma: no cover - OpenCV fails only on absurd input
        raise InputError(
            f"OpenCV could not encode a {image.dtype} image of shape {image.shape} as {suffix}"
        )
    return buf.tobytes()


def write_image(path: str | Path, image: np.ndarray) -> Path:
    """Write ``image`` (format from the suffix, PNG recommended), atomically.

    Parameters
    ----------
    path : path-like
        Destination; its suffix picks the encoder.
    image : ndarray, shape (h, w) or (h, w, 3)
        ``uint8`` or ``uint16``, BGR for colour.

    Returns
    -------
    path : Path
    """
    path = Path(path)
    image = _check_writable(image)
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(
            f"{path}: unknown image suffix {path.suffix!r}; expected one of "
            f"{', '.join(IMAGE_SUFFIXES)}"
        )
    try:
        data = encode_image(image, suffix)
    except InputError as exc:  # pragma: no cover - OpenCV fails only on absurd input
        raise exc.add_context(path=path) from None
    return atomic_write_bytes(path, data)


def read_stereo_pair(
    left: str | Path, right: str | Path, mode: ImageMode = "color"
) -> tuple[np.ndarray, np.ndarray]:
    """Read a left/right image pair and check that both have the same size.

    Returns
    -------
    left, right : ndarray, shape (h, w) or (h, w, 3)

    Raises
    ------
    DataFormatError
        If either file is unusable or the sizes differ (both sizes are named).
    """
    img_l = read_image(left, mode)
    img_r = read_image(right, mode)
    if img_l.shape[:2] != img_r.shape[:2]:
        hl, wl = img_l.shape[:2]
        hr, wr = img_r.shape[:2]
        raise DataFormatError(
            f"left and right images differ in size: left {left} is {wl}x{hl}, "
            f"right is {wr}x{hr} (width x height); a stereo pair needs equal sizes",
            path=right,
        )
    return img_l, img_r


_PAIR_RE = re.compile(r"^(left|right)[_-]?(\d+)$", re.IGNORECASE)


def find_stereo_pairs(folder: str | Path) -> tuple[list[tuple[Path, Path]], list[str]]:
    """Find ``left<N>``/``right<N>`` image pairs in a folder (matching numbers).

    ``left01.jpg`` pairs with ``right01.jpg`` (also ``left_1.png``/``right-1.png``);
    numbers are compared as integers, so ``left1`` pairs with ``right01``.

    Returns
    -------
    pairs : list of (Path, Path)
        Sorted by number.
    unmatched : list of str
        Names of images with no partner (to report, not an error).

    Raises
    ------
    DataFormatError
        If ``folder`` is not a folder or holds no pair at all.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError("expected a folder of left*/right* images", path=folder)
    found: dict[str, dict[int, Path]] = {"left": {}, "right": {}}
    for f in sorted(folder.iterdir()):
        if not f.is_file() or f.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        m = _PAIR_RE.match(f.stem)
        if m:
            side, num = m.group(1).lower(), int(m.group(2))
            found[side].setdefault(num, f)
    common = sorted(set(found["left"]) & set(found["right"]))
    unmatched = sorted(found[s][n].name for s in found for n in found[s] if n not in common)
    if not common:
        raise DataFormatError(
            f"no stereo pairs found: expected images named left<N> and right<N> with matching "
            f"numbers (e.g. left01.jpg, right01.jpg); found {len(found['left'])} left and "
            f"{len(found['right'])} right images",
            path=folder,
        )
    return [(found["left"][n], found["right"][n]) for n in common], unmatched


# --- disparity maps -------------------------------------------------------------------------


def _disparity_from_png(path: Path, scale: float) -> np.ndarray:
    raw = read_image(path, "unchanged")
    if raw.ndim == 3:
        if (
            raw.shape[2] >= 3
            and np.array_equal(raw[..., 0], raw[..., 1])
            and np.array_equal(raw[..., 1], raw[..., 2])
        ):
            raw = raw[..., 0]
        else:
            raise DataFormatError(
                f"expected a single-channel disparity image, got {raw.shape[2]} channels", path=path
            )
    if raw.dtype not in (np.uint8, np.uint16):
        raise DataFormatError(f"expected an 8- or 16-bit disparity PNG, got {raw.dtype}", path=path)
    disp = raw.astype(np.float32) / np.float32(scale)
    disp[raw == 0] = np.nan
    return disp


def _disparity_from_npy(path: Path, scale: float) -> np.ndarray:
    try:
        loaded = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DataFormatError("disparity file not found", path=path) from None
    except (OSError, ValueError) as exc:
        raise DataFormatError(f"cannot read as a numpy array file ({exc})", path=path) from None
    if isinstance(loaded, np.lib.npyio.NpzFile):
        with loaded:
            if not loaded.files:
                raise DataFormatError("the .npz archive holds no array", path=path)
            arr = loaded[loaded.files[0]]
    else:
        arr = loaded
    return _check_float_disparity(arr, path) / np.float32(scale)


def _check_float_disparity(arr: np.ndarray, path: Path) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number):
        raise DataFormatError(
            f"expected a 2-D numeric disparity array, got shape {arr.shape} dtype {arr.dtype}",
            path=path,
        )
    disp = arr.astype(np.float32)
    disp[~np.isfinite(disp)] = np.nan
    return disp


_PFM_HEADER = re.compile(rb"(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s")


def read_pfm(path: str | Path) -> np.ndarray:
    """Read a PFM (portable float map) file, the format of Middlebury's ground truth.

    Written by hand: OpenCV's PFM support is not in every build. Rows are stored
    bottom to top; the sign of the scale line gives the byte order.

    Returns
    -------
    image : ndarray of float32, shape (h, w) or (h, w, 3), top row first
    """
    path = Path(path)
    data = _read_bytes(path, "PFM file")
    if not data.startswith((b"Pf", b"PF")):
        raise DataFormatError(
            "not a PFM file: expected the header 'Pf' (grey) or 'PF' (colour)", path=path, line=1
        )
    m = _PFM_HEADER.match(data)
    if m is None:
        raise DataFormatError(
            "PFM header: expected 'Pf', integer width and height, and a float "
            "scale, each followed by white space",
            path=path,
            line=1,
        )
    width, height, scale = int(m.group(2)), int(m.group(3)), float(m.group(4))
    if width <= 0 or height <= 0 or scale == 0:
        raise DataFormatError(f"PFM header: bad size {width}x{height} or zero scale", path=path)
    header_end = m.end()  # the raster starts after the one white-space byte after the scale
    channels = 3 if m.group(1) == b"PF" else 1
    count = width * height * channels
    dtype = np.dtype("<f4" if scale < 0 else ">f4")
    if len(data) - header_end < count * 4:
        raise DataFormatError(
            f"PFM raster truncated: expected {count * 4} bytes for {width}x{height}x{channels}, "
            f"got {len(data) - header_end}",
            path=path,
            offset=header_end,
        )
    img = np.frombuffer(data, dtype=dtype, count=count, offset=header_end)
    img = img.reshape((height, width, channels) if channels == 3 else (height, width))
    return np.ascontiguousarray(img[::-1]).astype(np.float32)


def write_pfm(path: str | Path, image: np.ndarray) -> Path:
    """Write a float image as little-endian PFM (see :func:`read_pfm`), atomically."""
    img = np.asarray(image, dtype="<f4")
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise InputError(f"Expected shape (h, w) or (h, w, 3) for PFM, got {img.shape}")
    magic = b"PF" if img.ndim == 3 else b"Pf"
    header = magic + f"\n{img.shape[1]} {img.shape[0]}\n-1.0\n".encode("ascii")
    return atomic_write_bytes(path, header + np.ascontiguousarray(img[::-1]).tobytes())


def _disparity_from_pfm(path: Path, scale: float) -> np.ndarray:
    return _check_float_disparity(read_pfm(path), path) / np.float32(scale)


_DISPARITY_READERS: dict[str, Callable[[Path, float], np.ndarray]] = {
    ".png": _disparity_from_png,
    ".pgm": _disparity_from_png,
    ".tif": _disparity_from_png,
    ".tiff": _disparity_from_png,
    ".npy": _disparity_from_npy,
    ".npz": _disparity_from_npy,
    ".pfm": _disparity_from_pfm,
}


def read_disparity(path: str | Path, scale: float = 1.0) -> np.ndarray:
    """Read a disparity map (ground truth or saved), unknown pixels as NaN.

    Parameters
    ----------
    path : path-like
        ``.png``/``.pgm``/``.tif`` (8 or 16 bit integer, ``0`` = unknown),
        ``.npy``/``.npz`` (first array) or ``.pfm`` (float, ``inf``/``nan`` = unknown).
    scale : float
        Stored value per pixel of disparity: the file's values are divided by it
        (1 for the Middlebury aloe PNG at full size, 256 for KITTI's 16-bit PNGs).

    Returns
    -------
    disparity : ndarray of float32, shape (h, w)
        Disparity in pixels, NaN where unknown.
    """
    path = Path(path)
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"scale must be a positive number, got {scale}")
    reader = _DISPARITY_READERS.get(path.suffix.lower())
    if reader is None:
        raise DataFormatError(
            f"unknown disparity file type {path.suffix!r}; expected one of "
            f"{', '.join(sorted(_DISPARITY_READERS))}",
            path=path,
        )
    if not path.exists():
        raise DataFormatError("disparity file not found", path=path)
    return reader(path, scale)


def disparity_to_color(disparity: np.ndarray, max_disparity: float | None = None) -> np.ndarray:
    """A colour picture of a disparity map (near = warm), unknown pixels black.

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Pixels; NaN or negative = unknown.
    max_disparity : float, optional
        Value shown at the top of the colour map (default: the 99th percentile).

    Returns
    -------
    image : ndarray of uint8, shape (h, w, 3), BGR
    """
    cv2 = _cv2()
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2:
        raise InputError(f"Expected a disparity map of shape (h, w), got shape {d.shape}")
    known = np.isfinite(d) & (d >= 0)
    if max_disparity is None:
        max_disparity = float(np.percentile(d[known], 99)) if known.any() else 1.0
    scaled = np.clip(np.where(known, d, 0) / max(max_disparity, 1e-6) * 255, 0, 255)
    color = cv2.applyColorMap(scaled.astype(np.uint8), cv2.COLORMAP_TURBO)
    color[~known] = 0
    return color


def side_by_side(left: np.ndarray, right: np.ndarray, lines: int = 16) -> np.ndarray:
    """Left and right image next to each other with ``lines`` horizontal lines across both:
    on a rectified pair every feature sits on the same line in both halves.

    Parameters
    ----------
    left, right : ndarray, shape (h, w) or (h, w, 3)
        8-bit images of equal size.
    lines : int
        Number of evenly spaced green lines (0 = none).

    Returns
    -------
    image : ndarray of uint8, shape (h, 2 w, 3), BGR
    """
    cv2 = _cv2()
    left, right = np.asarray(left), np.asarray(right)
    if left.shape[:2] != right.shape[:2]:
        raise InputError(f"left {left.shape[:2]} and right {right.shape[:2]} differ in size")
    halves = [
        cv2.cvtColor(im, cv2.COLOR_GRAY2BGR) if im.ndim == 2 else im[..., :3]
        for im in (left, right)
    ]
    out = np.ascontiguousarray(np.concatenate(halves, axis=1).astype(np.uint8))
    h = out.shape[0]
    for i in range(lines):
        y = int(round((i + 0.5) * h / lines))
        cv2.line(out, (0, y), (out.shape[1] - 1, y), (0, 255, 0), 1)
    return out
