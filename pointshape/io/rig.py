"""Rig files, read and written in one place: the rig JSON and the YAML device config.

- the rig JSON: :meth:`StereoRig.to_dict` keys, written by :func:`write_rig_json`, by the
  simulator and by ``pointshape calibrate stereo`` (same keys), read by :func:`read_rig_json`;
- the device config YAML (``configs/devices/stereo_rig.yaml``; see :class:`RigConfig`).

:func:`load_rig` dispatches on the suffix.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from pointshape.errors import ConfigError, DataFormatError, InputError
from pointshape.frames import check_transform, transform_from
from pointshape.io.outdir import atomic_write_json
from pointshape.rig import StereoRig

__all__ = ["RigConfig", "load_rig", "read_rig_config", "read_rig_json", "write_rig_json"]


def read_rig_json(path: str | Path) -> StereoRig:
    """Read a rig JSON (simulator or calibration output).

    Raises
    ------
    DataFormatError
        Missing or unreadable file, invalid JSON (with its line), missing or malformed keys.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFormatError("rig file not found", path=path) from None
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFormatError(f"cannot read rig file ({exc})", path=path) from None
    return StereoRig.from_dict(data, path)


def write_rig_json(rig: StereoRig, path: str | Path, **extra: Any) -> Path:
    """Write :meth:`StereoRig.to_dict` (plus ``extra`` keys) as JSON, atomically."""
    return atomic_write_json(path, {**rig.to_dict(), **extra})


def read_rig_config(path: str | Path) -> StereoRig:
    """Read a rig device config YAML (see :class:`RigConfig`)."""
    from pointshape.io.yamlio import load_model

    path = Path(path)
    cfg, _ = load_model(path, RigConfig)
    return cfg.to_rig(base_dir=path.parent, source=path)


def load_rig(path: str | Path) -> StereoRig:
    """Read a rig from a ``.json`` (rig or calibration output) or ``.yaml`` device config."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        return read_rig_json(path)
    if suffix in (".yaml", ".yml"):
        return read_rig_config(path)
    raise DataFormatError(
        f"unknown rig file type {path.suffix!r}; expected .json (rig or "
        "calibration output) or .yaml (device config)",
        path=path,
    )


# --- device config --------------------------------------------------------------------------


class CameraConfig(BaseModel):
    """Pinhole intrinsics of one camera, pixels."""

    model_config = ConfigDict(extra="forbid")

    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    dist: list[float] = Field(default_factory=lambda: [0.0] * 5, min_length=4, max_length=14)

    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


class PoseConfig(BaseModel):
    """A pose as translation (metres) plus intrinsic z-y'-x'' Euler angles (degrees),
    or as a full 4x4 ``matrix``."""

    model_config = ConfigDict(extra="forbid")

    translation_m: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3
    )
    euler_zyx_deg: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3
    )
    matrix: list[list[float]] | None = None

    def to_matrix(self) -> np.ndarray:
        if self.matrix is not None:
            return check_transform(self.matrix)
        from pointshape.frames import matrix_from_euler_zyx

        return transform_from(
            matrix_from_euler_zyx(self.euler_zyx_deg, degrees=True), self.translation_m
        )


class RigConfig(BaseModel):
    """``configs/devices/stereo_rig.yaml``: a stereo head with a vergence angle.

    The cameras are given either by ``calibration`` (a calibration or rig JSON,
    relative to the config file) or by ``left``/``right`` intrinsics plus
    ``baseline_m`` (parallel cameras side by side along ``x``, zero vergence). That
    geometry, and ``camera_left2world``, is the head as calibrated (at the vergence the
    calibration file records, 0 for inline cameras); ``vergence_deg`` then turns both
    cameras from there (:meth:`StereoRig.with_vergence`).
    """

    model_config = ConfigDict(extra="forbid")

    name: str = "stereo_rig"
    description: str = ""
    image_size: tuple[int, int] | None = None
    calibration: str | None = None
    left: CameraConfig | None = None
    right: CameraConfig | None = None
    baseline_m: float | None = Field(None, gt=0, le=10)
    vergence_deg: float = Field(0.0, gt=-90, lt=90)
    fixation_distance_m: float | None = Field(None, gt=0)
    camera_left2world: PoseConfig = Field(default_factory=PoseConfig)
    tracker2camera: PoseConfig | None = None
    alpha: float = Field(0.0, ge=-1, le=1)

    @model_validator(mode="after")
    def _one_source(self) -> RigConfig:
        inline = [k for k in ("left", "right", "baseline_m") if getattr(self, k) is not None]
        if self.calibration is not None and inline:
            raise ValueError(
                f"give either 'calibration' or inline cameras, not both (also "
                f"given: {', '.join(inline)})"
            )
        if self.calibration is None:
            missing = [
                k for k in ("left", "right", "baseline_m", "image_size") if getattr(self, k) is None
            ]
            if missing:
                raise ValueError(f"without 'calibration', the rig needs {', '.join(missing)}")
        return self

    def to_rig(self, base_dir: Path = Path("."), source: str | Path = "<config>") -> StereoRig:
        extra: dict[str, Any] = {
            "camera_left2world": self.camera_left2world.to_matrix(),
            "tracker2camera": None
            if self.tracker2camera is None
            else self.tracker2camera.to_matrix(),
            "alpha": self.alpha,
        }
        try:
            if self.calibration is not None:
                calib_path = Path(self.calibration).expanduser()
                if not calib_path.is_absolute():
                    calib_path = base_dir / calib_path
                base = read_rig_json(calib_path)
                if self.image_size is not None and tuple(self.image_size) != base.image_size:
                    raise ConfigError(
                        f"{source}: image_size {list(self.image_size)} differs from "
                        f"the calibration's {list(base.image_size)}"
                    )
                rig = replace(base, fixation_distance_m=None, **extra)
            elif self.left is None or self.right is None or self.baseline_m is None:
                raise ConfigError(
                    f"{source}: without 'calibration', the rig needs left, right and baseline_m"
                )
            else:
                rig = StereoRig(
                    image_size=self.image_size,
                    K_left=self.left.K(),
                    dist_left=self.left.dist,
                    K_right=self.right.K(),
                    dist_right=self.right.dist,
                    R=np.eye(3),
                    T=[-float(self.baseline_m), 0.0, 0.0],
                    **extra,
                )
        except InputError as exc:
            raise ConfigError.from_error(exc, path=source) from None
        rig = rig.with_vergence(self.vergence_deg)
        if self.fixation_distance_m is not None:
            rig = replace(rig, fixation_distance_m=self.fixation_distance_m)
        return rig
