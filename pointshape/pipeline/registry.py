"""Step registry: every pipeline step is a pydantic parameter model plus a function.

A step module declares::

    class FilterParams(StepParams):
        op: Literal["filter_outliers"] = "filter_outliers"
        std_ratio: float = Field(2.0, gt=0)

    @register_step(FilterParams)
    def filter_outliers(ctx: RunContext, params: FilterParams) -> None:
        ...

The function only validates nothing more and calls the library; no algorithm
lives here. Step modules in ``pointshape.pipeline.steps`` are imported
automatically.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict

if TYPE_CHECKING:
    from pointshape.pipeline.context import RunContext


class StepParams(BaseModel):
    """Base of every step's parameters: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", validate_default=True)

    #: Optional name of the step, for ``--set ID.key=value`` and the manifest.
    id: str | None = None


StepFunction = Callable[["RunContext", Any], None]

_STEPS: dict[str, tuple[type[StepParams], StepFunction]] = {}


def register_step(params_cls: type[StepParams]) -> Callable[[StepFunction], StepFunction]:
    """Register ``fn`` as the step whose ``op`` is the default of ``params_cls.op``."""
    op = params_cls.model_fields["op"].default
    if not isinstance(op, str):
        raise TypeError(f"{params_cls.__name__}.op needs a string default (the step name)")

    def decorator(fn: StepFunction) -> StepFunction:
        if op in _STEPS and _STEPS[op][1] is not fn:
            raise RuntimeError(f"step {op!r} registered twice")
        _STEPS[op] = (params_cls, fn)
        return fn

    return decorator


def _load_step_modules() -> None:
    import pointshape.pipeline.steps as pkg

    for info in pkgutil.iter_modules(pkg.__path__):
        importlib.import_module(f"{pkg.__name__}.{info.name}")


def steps() -> dict[str, tuple[type[StepParams], StepFunction]]:
    """All registered steps, ``op -> (params model, function)``."""
    _load_step_modules()
    return dict(_STEPS)
