"""YAML pipelines: config models, step registry, runner."""

from pointshape.pipeline.config import Pipeline, apply_override, load_pipeline, parse_pipeline
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step, steps
from pointshape.pipeline.runner import RunReport, run_pipeline

__all__ = [
    "Pipeline",
    "RunContext",
    "RunReport",
    "StepParams",
    "apply_override",
    "load_pipeline",
    "parse_pipeline",
    "register_step",
    "run_pipeline",
    "steps",
]
