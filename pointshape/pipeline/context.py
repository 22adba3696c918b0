"""The state a pipeline run hands from step to step."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.cloud import Mesh
from pointshape.errors import ConfigError
from pointshape.frames import FrameGraph
from pointshape.io.outdir import path_inside
from pointshape.rig import StereoRig


@dataclass
class StereoState:
    """What the stereo steps hand on: rig, rectified images, disparity, horopter mask."""

    rig: StereoRig | None = None
    left: np.ndarray | None = None
    right: np.ndarray | None = None
    disparity: np.ndarray | None = None
    mask: np.ndarray | None = None


@dataclass
class TrackerCameraState:
    """What the tracker-camera steps hand on: the session's rig and the calibration's inliers.

    Attributes
    ----------
    rig : StereoRig or None
        The rig ``detect_markers`` used.
    markers : str or None
        Name of the cloud ``calibrate_tracker_camera`` fitted.
    inliers : ndarray of bool, shape (n_pairs,), or None
        Its inlier mask (RANSAC; all True without).
    """

    rig: StereoRig | None = None
    markers: str | None = None
    inliers: np.ndarray | None = None


@dataclass
class RunContext:
    """What steps read and write.

    Attributes
    ----------
    base_dir : Path
        Folder of the pipeline file; relative paths in step parameters resolve here.
    out_dir : Path
        The run's (staging) output folder; steps write their files here.
    input_path : Path or None
        The run's input (``--input`` or the pipeline's ``input``).
    units : str or None
        ``--units`` override of the tracker unit.
    seed : int
        Seed for every random step.
    clouds : dict
        Named ``open3d.t.geometry.PointCloud`` objects, in metres.
    cloud_frames : dict
        Frame name of each cloud in ``clouds``.
    frames : FrameGraph
        Transforms of the session.
    result : dict
        Body of ``result.json``, filled by the steps.
    outputs : list of str
        Files the steps wrote (names relative to ``out_dir``).
    meshes : dict of str to Mesh
        Triangle meshes made by steps (primitives), drawn by ``render`` and written by exports.
    stereo : StereoState
        The stereo steps' images, rig and disparity.
    tracker_camera : TrackerCameraState
        The tracker-camera steps' rig and inliers.
    state : dict
        Hand-over of an area that has no typed slot yet (add one rather than using this).
    """

    base_dir: Path
    out_dir: Path
    input_path: Path | None = None
    units: str | None = None
    seed: int = 0
    clouds: dict[str, Any] = field(default_factory=dict)
    cloud_frames: dict[str, str] = field(default_factory=dict)
    frames: FrameGraph = field(default_factory=FrameGraph)
    result: dict[str, Any] = field(default_factory=dict)
    outputs: list[str] = field(default_factory=list)
    #: Named triangle meshes for renders and exports (a bare ``(vertices, triangles, rgb)``
    #: tuple unpacks the same; :meth:`mesh_items` returns :class:`Mesh` objects).
    meshes: dict[str, Mesh] = field(default_factory=dict)
    inputs: list[Path] = field(default_factory=list)
    stereo: StereoState = field(default_factory=StereoState)
    tracker_camera: TrackerCameraState = field(default_factory=TrackerCameraState)
    #: Hand-over of an area without a typed slot yet, keyed by area.
    state: dict[str, Any] = field(default_factory=dict)
    #: Label of the step now running (set by the runner, used in messages).
    step: str = ""

    def resolve(self, path: str | Path) -> Path:
        """Resolve a path from a step parameter against the pipeline's folder."""
        p = Path(path).expanduser()
        return p if p.is_absolute() else (self.base_dir / p).resolve()

    def require_input(self) -> Path:
        """The run's input path; an error if neither ``--input`` nor the pipeline gave one."""
        if self.input_path is None:
            raise ConfigError(f"step {self.step}: no input; pass --input PATH or set 'input:'")
        return self.input_path

    def cloud(self, name: str):
        """The cloud called ``name``; an error naming the step if no earlier step made it."""
        try:
            return self.clouds[name]
        except KeyError:
            have = ", ".join(sorted(self.clouds)) or "none"
            raise ConfigError(
                f"step {self.step}: needs cloud {name!r}, which no earlier step produced "
                f"(clouds so far: {have})"
            ) from None

    def put_cloud(self, name: str, pcd, frame: str = "world") -> None:
        """Store a cloud for later steps."""
        self.clouds[name] = pcd
        self.cloud_frames[name] = frame

    def put_mesh(self, name: str, mesh: Mesh) -> None:
        """Store a mesh for renders and exports."""
        self.meshes[name] = Mesh(*mesh)

    def mesh_items(self) -> list[tuple[str, Mesh]]:
        """The meshes so far, as :class:`Mesh` (in the order they were made)."""
        return [(name, Mesh(*m)) for name, m in self.meshes.items()]

    def output(self, filename: str) -> Path:
        """Path of an output file in the run folder; records it in the manifest.

        Raises
        ------
        ConfigError
            If ``filename`` would lie outside the run folder (absolute, ``..``, a link out).
        """
        path = path_inside(self.out_dir, filename)
        if filename not in self.outputs:
            self.outputs.append(filename)
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def add_input(self, path: Path) -> None:
        """Record a file the run read (its checksum goes into the manifest)."""
        if path not in self.inputs:
            self.inputs.append(path)
