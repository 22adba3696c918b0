"""Pipeline configuration: a YAML file with an ordered list of steps discriminated by ``op``."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Annotated, Any, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pointshape.errors import ConfigError
from pointshape.io.yamlio import Lines, format_validation_error, line_of, load_mapping
from pointshape.pipeline.registry import StepParams, steps

#: A name that becomes a cloud key or a file name in the run folder: letters, digits, ``_``,
#: ``.``, ``-``, not starting with a dot (no ``..``, no hidden files), at most 100 characters.
PLAIN_NAME = r"^[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}$"
_PLAIN = re.compile(PLAIN_NAME)
#: Step parameters that name a cloud, a mesh or an output file (a list: each item). Every
#: step's keys of these names are checked, so a new step that reuses them is covered.
NAME_FIELDS = frozenset(
    {"output", "cloud", "name", "overlay", "components_cloud", "combined", "markers", "pairs_name"}
)


class PipelineHeader(BaseModel):
    """Top-level keys of a pipeline file (besides ``steps``)."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(pattern=PLAIN_NAME)
    description: str = ""
    #: Default input (file or folder), relative to the pipeline file; ``--input`` overrides it.
    input: str | None = None
    #: Seed of every random step of the run.
    seed: int = Field(0, ge=0)


class Pipeline(PipelineHeader):
    steps: list[Any] = Field(min_length=1)
    #: Where the pipeline came from (for relative paths and messages).
    source: Path = Path("<memory>")


def _pipeline_model() -> type[BaseModel]:
    registered = steps()
    models = tuple(cls for cls, _ in registered.values())
    step_union = Annotated[Union[models], Field(discriminator="op")]  # noqa: UP007

    class _PipelineModel(PipelineHeader):
        steps: list[step_union] = Field(min_length=1)  # type: ignore[valid-type]

    return _PipelineModel


def _parse_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def apply_override(data: dict[str, Any], assignment: str) -> dict[str, Any]:
    """Apply one ``--set key.path=value`` to the raw pipeline mapping (returns a copy).

    The first part of the path is a top-level key (``seed``, ``input``), ``steps``
    followed by an index, or the ``id`` or ``op`` of one step.
    """
    key, sep, raw = assignment.partition("=")
    parts = [p for p in key.strip().split(".") if p]
    if not sep or not parts:
        raise ConfigError(f"--set {assignment!r}: expected key.path=value")
    data = copy.deepcopy(data)
    node: Any = data
    head = parts[0]
    step_list = data.get("steps") if isinstance(data.get("steps"), list) else []
    if head != "steps" and head not in PipelineHeader.model_fields:
        matches = [
            i
            for i, s in enumerate(step_list)
            if isinstance(s, dict) and head in (s.get("id"), s.get("op"))
        ]
        if not matches:
            known = sorted(
                {str(s.get("id") or s.get("op")) for s in step_list if isinstance(s, dict)}
            )
            raise ConfigError(
                f"--set {key}: no top-level key or step named {head!r}; "
                f"steps: {', '.join(known)}; "
                f"top-level keys: {', '.join(PipelineHeader.model_fields)}"
            )
        if len(matches) > 1:
            raise ConfigError(
                f"--set {key}: {len(matches)} steps have op {head!r}; give one of them an 'id' "
                f"or use steps.<index>.{'.'.join(parts[1:])}"
            )
        parts = ["steps", matches[0], *parts[1:]]
    for i, part in enumerate(parts[:-1]):
        nxt: Any
        if isinstance(node, list):
            try:
                nxt = node[int(part)]
            except (ValueError, IndexError):
                raise ConfigError(f"--set {key}: no list item {part!r}") from None
        elif isinstance(node, dict):
            nxt = node.setdefault(part, {})
        else:
            raise ConfigError(f"--set {key}: {'.'.join(map(str, parts[: i + 1]))} is not a mapping")
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        try:
            node[int(last)] = _parse_value(raw)
        except (ValueError, IndexError):
            raise ConfigError(f"--set {key}: no list item {last!r}") from None
    elif isinstance(node, dict):
        node[last] = _parse_value(raw)
    else:
        raise ConfigError(f"--set {key}: parent is not a mapping")
    return data


def _name_problems(data: dict[str, Any], source: str, lines: Lines) -> list[tuple[str, str]]:
    """``(key path, message)`` for every name (pipeline ``name``, :data:`NAME_FIELDS`) not plain.

    Checked on the raw mapping so that a step's own pattern and this one give one message,
    and so that a name can never carry a path (``../x``, ``/abs``) into the run folder.
    """
    found: list[tuple[tuple[Any, ...], Any]] = []
    if "name" in data:
        found.append((("name",), data["name"]))
    step_list = data.get("steps")
    for i, step in enumerate(step_list if isinstance(step_list, list) else []):
        if not isinstance(step, dict):
            continue
        for key in sorted(NAME_FIELDS & {k for k in step if isinstance(k, str)}):
            value = step[key]
            if isinstance(value, list):
                found.extend((("steps", i, key, j), v) for j, v in enumerate(value))
            elif value is not None:
                found.append((("steps", i, key), value))
    problems = []
    for loc, value in found:
        if isinstance(value, str) and _PLAIN.match(value):
            continue
        line = line_of(lines, loc)
        where = f"{source}:{line}" if line is not None else source
        key = ".".join(str(p) for p in loc)
        problems.append(
            (
                key,
                f"{where}: {key}: {value!r} is not a plain name (1-100 letters, digits, '_', "
                "'.', '-', not starting with '.'); it names a cloud or a file in the run folder",
            )
        )
    return problems


def parse_pipeline(
    data: Any, source: str | Path = "<memory>", lines: Lines | None = None
) -> Pipeline:
    """Validate a raw pipeline mapping; every problem is reported at once."""
    source = Path(source)
    if not isinstance(data, dict):
        raise ConfigError(f"{source}:1: expected a mapping with 'name' and 'steps'")
    names = _name_problems(data, str(source), lines or {})
    try:
        model = _pipeline_model().model_validate(data)
    except ValidationError as exc:
        found = format_validation_error(exc, str(source), lines or {}, data)
        flagged = {key for key, _ in names}
        rest = [m for m in found if m.split(": ", 2)[1:2] and m.split(": ", 2)[1] not in flagged]
        raise ConfigError([m for _, m in names] + rest) from None
    if names:
        raise ConfigError([m for _, m in names])
    return Pipeline(
        **{k: getattr(model, k) for k in PipelineHeader.model_fields},
        steps=list(model.steps),
        source=source,
    )


def load_pipeline(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Pipeline:
    """Read, override (``--set``) and validate a pipeline YAML file."""
    data, lines = load_mapping(path)
    for assignment in overrides:
        data = apply_override(data, assignment)
    return parse_pipeline(data, path, lines)


def step_label(index: int, params: StepParams) -> str:
    """``"2:filter_outliers"`` or the step's id: how a step is named in messages and manifests."""
    return params.id or f"{index}:{params.op}"  # type: ignore[attr-defined]
