"""Shape steps: ``read_cloud``, ``retrieve_shapes``, ``export_meshes``.

They only validate parameters and call :mod:`pointshape.io.clouds`,
:func:`pointshape.primitives.retrieval.retrieve_shapes` and
:mod:`pointshape.primitives.meshes`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step

_NAME = r"^[A-Za-z0-9_.-]+$"


# --------------------------------------------------------------------------- read_cloud
class ReadCloudParams(StepParams):
    """Read the run's input point-cloud file (PLY, PCD, XYZ, CSV) into metres."""

    op: Literal["read_cloud"] = "read_cloud"
    units: Literal["m", "cm", "mm", "in"] = Field(
        "m", description="length unit of the file; --units overrides"
    )
    crop_min: list[float] | None = Field(
        None, min_length=3, max_length=3, description="keep points >= this corner (m)"
    )
    crop_max: list[float] | None = Field(
        None, min_length=3, max_length=3, description="keep points <= this corner (m)"
    )
    background_gap: float | None = Field(
        None,
        gt=0,
        le=10,
        description="drop what lies behind the first empty depth gap of this many metres "
        "from the sensor (data-derived crop; None: off)",
    )
    voxel_size: float | None = Field(
        None, gt=0, le=10, description="Open3D voxel_down_sample edge, m (None: keep all)"
    )
    output: str = Field("points", min_length=1, description="name of the cloud made")
    frame: str = Field("world", min_length=1, description="frame the file's points are in")


@register_step(ReadCloudParams)
def read_cloud(ctx: RunContext, p: ReadCloudParams) -> None:
    import numpy as np

    from pointshape.cloud import attributes_of, n_points, points_of, to_cloud
    from pointshape.errors import DataFormatError
    from pointshape.io.clouds import read_cloud as read
    from pointshape.units import metres_per_unit

    path = ctx.require_input()
    ctx.add_input(path)
    pcd = read(path)
    n_read = n_points(pcd)
    unit = ctx.units or p.units
    scale = metres_per_unit(unit)
    pts = points_of(pcd) * scale
    attrs = attributes_of(pcd)
    keep = np.ones(len(pts), dtype=bool)
    if p.crop_min is not None:
        keep &= (pts >= np.asarray(p.crop_min)).all(axis=1)
    if p.crop_max is not None:
        keep &= (pts <= np.asarray(p.crop_max)).all(axis=1)
    if not keep.any():
        raise DataFormatError(
            f"no point inside the crop box {p.crop_min} .. {p.crop_max} (m, after the unit "
            f"{unit!r}); the cloud spans {pts.min(axis=0).round(3).tolist()} .. "
            f"{pts.max(axis=0).round(3).tolist()}",
            path=path,
        )
    if p.background_gap is not None:
        from pointshape.segmentation.depth import foreground_mask

        keep[keep] = foreground_mask(pts[keep], gap=p.background_gap)
        ctx.result["n_points_background"] = int(len(pts) - keep.sum())
    pcd = to_cloud(pts[keep], **{k: v[keep] for k, v in attrs.items()})
    if p.voxel_size is not None:
        pcd = pcd.voxel_down_sample(p.voxel_size)
        # Open3D's parallel hash map returns the voxels in a varying order, and the
        # mixture's start depends on point order: sort them for reproducible runs.
        order = np.lexsort(points_of(pcd).T[::-1])
        pcd = to_cloud(
            points_of(pcd)[order], **{k: v[order] for k, v in attributes_of(pcd).items()}
        )
    ctx.put_cloud(p.output, pcd, p.frame)
    ctx.result["n_points_read"] = n_read
    ctx.result["n_points"] = n_points(pcd)
    ctx.result["units"] = unit
    ctx.result["cloud_file"] = str(path)


# --------------------------------------------------------------------------- retrieve_shapes
class OutlierRules(BaseModel):
    """Parameters of :func:`pointshape.segmentation.outliers.mixture_outliers`."""

    model_config = ConfigDict(extra="forbid")

    enabled: bool = True
    alpha: float = Field(1e-3, ge=0, lt=1, description="rule 1: Mahalanobis tail")
    min_membership: float = Field(0.3, ge=0, le=1, description="rule 2: largest responsibility")
    min_weight: float = Field(0.05, ge=0, le=1, description="rule 3: light components")
    density_ratio: float = Field(0.1, ge=0, le=10, description="rule 3: sparse components")


class MergeRules(BaseModel):
    """Parameters of :class:`pointshape.primitives.merge.PrimitiveMerger`.

    Their bounds are written once, in ``pointshape.primitives.merge.PARAMETER_BOUNDS``: the
    validator below hands the block to the merger's own check.
    """

    model_config = ConfigDict(extra="forbid")

    shapes: list[Literal["sphere", "cylinder", "plane"]] = Field(
        default_factory=lambda: ["sphere", "cylinder", "plane"], min_length=1
    )
    noise: float | None = Field(None, description="m; None: estimated")
    noise_floor: float = Field(2e-4, description="m")
    tol: float = Field(3.0, description="fit at the noise: scale <= tol*noise")
    point_tol: float = Field(4.0, description="point of a primitive: <= this*noise")
    min_points: int = 20
    min_fraction: float = 0.06
    min_sphere_coverage: float = 0.2
    min_cylinder_coverage: float = 0.3
    reject_cones_deg: float | None = Field(
        10.0,
        description="no primitive where a cone of this half-angle fits "
        "clearly better (a bottle's shoulder); null: off",
    )
    max_radius_change: float | None = Field(
        0.1,
        description="a cylinder's slice radii: median |r_slice - r| / r at most this "
        "(a jug is no cylinder); null: off",
    )
    grow: bool = Field(
        True,
        description="refit a sphere or cylinder over the unexplained points near it "
        "when that explains them better (a wall's second arc)",
    )
    max_on_larger: float | None = Field(
        0.5,
        description="no sphere or cylinder with more than this share of its points on "
        "larger primitives (a box's rounded edge); null: off",
    )
    n_neighbors: int = 8
    min_shared: int = 3
    max_fit_points: int = 300
    max_points: int | None = Field(
        5000, description="steps 1-4 decide on a subset of this size (None: all)"
    )
    n_refine: int = 2
    loss: Literal["linear", "soft_l1", "huber", "cauchy"] = "soft_l1"

    @model_validator(mode="after")
    def _bounds(self) -> MergeRules:
        from pointshape.errors import InputError
        from pointshape.primitives.merge import PrimitiveMerger

        try:
            PrimitiveMerger(**(self.model_dump() | {"shapes": tuple(self.shapes)}))._validate()
        except InputError as exc:
            raise ValueError(str(exc)) from None
        return self


class RetrieveShapesParams(StepParams):
    """MDL-GMM, mixture outliers, whole primitives, classifier posterior, covariance match."""

    op: Literal["retrieve_shapes"] = "retrieve_shapes"
    cloud: str = Field("points", min_length=1)
    k0: int = Field(20, ge=1, le=200, description="initial number of Gaussians")
    max_samples: int | None = Field(
        5000, ge=10, description="EM on at most this many points (None: all)"
    )
    features: Literal["paper", "extended"] = "extended"
    matching: Literal["fitted", "eigen"] = Field(
        "fitted",
        description="covariance matching from the fitted frame, axis held (fitted), or "
        "from the eigenvectors (eigen: the paper's start)",
    )
    passes: int = Field(
        2,
        ge=1,
        le=2,
        description="2: a second mixture and merge on what no primitive explains, when it "
        "is at least min_unexplained of the inliers; 1: one pass",
    )
    min_unexplained: float = Field(
        0.1, ge=0, le=1, description="share of unexplained inliers that starts the second pass"
    )
    outliers: OutlierRules = Field(default_factory=OutlierRules)
    merge: MergeRules = Field(default_factory=MergeRules)
    components_cloud: str | None = Field(
        "components", description="also store the cloud labelled by GMM component (None: no)"
    )
    mesh_resolution: int = Field(48, ge=3, le=512)


@register_step(RetrieveShapesParams)
def retrieve_shapes(ctx: RunContext, p: RetrieveShapesParams) -> None:
    from pointshape.cloud import attributes_of, points_of, to_cloud
    from pointshape.errors import InputError
    from pointshape.primitives.meshes import TYPE_COLORS, primitive_mesh
    from pointshape.primitives.retrieval import retrieve_shapes as retrieve

    pcd = ctx.cloud(p.cloud)
    frame = ctx.cloud_frames.get(p.cloud, "world")
    pts = points_of(pcd)
    rules = p.outliers.model_dump()
    outliers = rules.pop("enabled") and rules
    try:
        res = retrieve(
            pts,
            k0=p.k0,
            features=p.features,
            outliers=outliers,
            merge=p.merge.model_dump() | {"shapes": tuple(p.merge.shapes)},
            random_state=ctx.seed,
            max_samples=p.max_samples,
            matching=p.matching,
            passes=p.passes,
            min_unexplained=p.min_unexplained,
        )
    except InputError as exc:
        raise InputError(f"step {ctx.step}: cloud {p.cloud!r}: {exc}") from None
    attrs = {k: v for k, v in attributes_of(pcd).items() if k != "label"}
    ctx.put_cloud(p.cloud, to_cloud(pts, **attrs, label=res.labels_.astype("int32")), frame)
    if p.components_cloud:
        ctx.put_cloud(
            p.components_cloud,
            to_cloud(pts, **attrs, label=res.component_labels.astype("int32")),
            frame,
        )
    for i, prim in enumerate(res.primitives):
        verts, tris = primitive_mesh(prim, p.mesh_resolution)
        ctx.meshes[f"primitive_{i}_{prim.type}"] = (verts, tris, TYPE_COLORS[prim.type])
    summary = res.to_json()
    ctx.result["n_points"] = ctx.result.get("n_points", summary["n_points"])
    ctx.result["n_outliers"] = ctx.result.get("n_outliers", 0) + summary["n_outliers"]
    ctx.result["primitives"] = summary["primitives"]
    ctx.result["retrieval"] = {
        "step": ctx.step,
        "frame": frame,
        "n_points": summary["n_points"],
        "n_mixture_outliers": summary["n_outliers"],
        "n_unexplained": summary["n_unexplained"],
        "n_components": summary["n_components"],
        "noise_m": summary["noise_m"],
        "mdl_path": [[int(k), float(v)] for k, v in res.gmm.mdl_path_],
        "merges": [
            {"components": m["components"], "shape": m["shape"]} for m in res.merger.merges_
        ],
        "rejected": res.merger.rejected_,
        "grown": res.merger.grown_,
        "seconds": {k: round(v, 6) for k, v in res.timings.items()},
    }
    if res.second_pass is not None:
        ctx.result["retrieval"]["second_pass"] = res.second_pass


# --------------------------------------------------------------------------- export_meshes
class ExportMeshesParams(StepParams):
    """Write each primitive's mesh (from ``retrieve_shapes``) as PLY and/or OBJ."""

    op: Literal["export_meshes"] = "export_meshes"
    formats: list[Literal["ply", "obj"]] = Field(
        default_factory=lambda: ["ply", "obj"], min_length=1
    )
    combined: str | None = Field(
        "primitives",
        pattern=_NAME,
        description="also write all meshes as one file with this stem (None: no)",
    )


@register_step(ExportMeshesParams)
def export_meshes(ctx: RunContext, p: ExportMeshesParams) -> None:
    import numpy as np

    from pointshape.primitives.meshes import write_mesh

    written = []
    for name, (verts, tris, rgb) in ctx.meshes.items():
        for fmt in dict.fromkeys(p.formats):
            write_mesh(ctx.output(f"{name}.{fmt}"), verts, tris, rgb)
            written.append(f"{name}.{fmt}")
    if p.combined and ctx.meshes:
        vs, ts, cs, offset = [], [], [], 0
        for verts, tris, rgb in ctx.meshes.values():
            vs.append(np.asarray(verts))
            ts.append(np.asarray(tris) + offset)
            cs.append(np.tile(rgb, (len(verts), 1)))
            offset += len(verts)
        for fmt in dict.fromkeys(p.formats):
            write_mesh(
                ctx.output(f"{p.combined}.{fmt}"),
                np.vstack(vs),
                np.vstack(ts),
                vertex_colors=np.vstack(cs),
            )
            written.append(f"{p.combined}.{fmt}")
    ctx.result.setdefault("exports", {})["meshes"] = written
