"""Safe YAML loading that remembers the line of every key and list item."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from pointshape.errors import ConfigError

Lines = dict[tuple[Any, ...], int]
Model = TypeVar("Model", bound=BaseModel)


def _walk(node: yaml.Node, path: tuple[Any, ...], lines: Lines, source: str) -> None:
    lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        seen: set[Any] = set()
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                continue  # a list or mapping as key: the constructor rejects it with its line
            key = key_node.value
            if key in seen:
                raise ConfigError(f"{source}:{key_node.start_mark.line + 1}: duplicate key {key!r}")
            seen.add(key)
            lines[path + (key,)] = key_node.start_mark.line + 1
            _walk(value_node, path + (key,), lines, source)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            _walk(item, path + (i,), lines, source)


def load_yaml(path: str | Path) -> tuple[Any, Lines]:
    """Load a YAML file with the safe loader.

    Returns
    -------
    data : object
        The document as plain Python objects.
    lines : dict
        1-based line number of every key path, e.g. ``("steps", 1, "std_ratio") -> 12``.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, not valid YAML or empty.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc})") from None
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise ConfigError(f"{path}: empty YAML document")
        lines: Lines = {}
        _walk(node, (), lines, str(path))
        data = loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{line}: invalid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML: {exc}") from None
    finally:
        loader.dispose()
    return data, lines


def load_mapping(path: str | Path) -> tuple[dict[str, Any], Lines]:
    """Like :func:`load_yaml` but the document must be a mapping."""
    data, lines = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(
            f"{path}:1: expected a mapping of keys to values, got {type(data).__name__}"
        )
    return data, lines


def load_model(path: str | Path, model: type[Model]) -> tuple[Model, Lines]:
    """Load a YAML mapping and validate it as ``model``.

    Returns
    -------
    config : model
    lines : dict
        As :func:`load_yaml` returns them.

    Raises
    ------
    ConfigError
        As :func:`load_mapping`, or every validation problem as ``file:line: key: message``.
    """
    data, lines = load_mapping(path)
    try:
        return model.model_validate(data), lines
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(path), lines, data)) from None


def line_of(lines: Lines, loc: tuple[Any, ...]) -> int | None:
    """Line of the longest prefix of ``loc`` that has one."""
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def format_validation_error(
    exc, source: str, lines: Lines, data: Any, tag: str = "op"
) -> list[str]:
    """Turn a pydantic ``ValidationError`` into ``file:line: key.path: message`` lines.

    Pydantic inserts the discriminator tag (the value of the key ``tag``: a pipeline
    step's ``op``, a simulated primitive's ``type``) into error locations; those
    components are dropped so the path matches the YAML.
    """
    problems = []
    for err in exc.errors():
        loc: list[Any] = []
        node = data
        for part in err["loc"]:
            if isinstance(node, dict) and part not in node and node.get(tag) == part:
                continue  # discriminator tag inserted by pydantic
            loc.append(part)
            if isinstance(node, dict):
                node = node.get(part)
            elif isinstance(node, list) and isinstance(part, int) and part < len(node):
                node = node[part]
            else:
                node = None
        line = line_of(lines, tuple(loc))
        where = f"{source}:{line}" if line is not None else source
        key = ".".join(str(p) for p in loc) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        if err["type"] not in ("missing", "extra_forbidden") and "input" in err:
            got = err["input"]
            if not isinstance(got, dict | list):
                msg += f" (got {got!r})"
        problems.append(f"{where}: {key}: {msg}")
    return problems
