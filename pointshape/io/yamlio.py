"""Safe YAML loading that remembers the line of every key and list item."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from pointshape.errors import ConfigError
from pointshape.limits import MAX_YAML_ALIAS_NODES, MAX_YAML_DEPTH

Lines = dict[tuple[Any, ...], int]
Model = TypeVar("Model", bound=BaseModel)


def _walk(node: yaml.Node, path: tuple[Any, ...], lines: Lines, source: str) -> None:
    """Record the line of every key path; each node is walked once (an alias is not re-walked).

    Iterative, with an explicit stack: the depth was checked by :func:`_check_events`.
    """
    walked: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[Any, ...]]] = [(node, path)]
    while stack:
        node, path = stack.pop()
        lines.setdefault(path, node.start_mark.line + 1)
        if id(node) in walked:
            continue  # reached again through an alias: its keys were recorded the first time
        walked.add(id(node))
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue  # a list or mapping as key: the constructor rejects it with its line
                key = key_node.value
                if key in seen:
                    raise ConfigError(
                        f"{source}:{key_node.start_mark.line + 1}: duplicate key {key!r}"
                    )
                seen.add(key)
                lines[path + (key,)] = key_node.start_mark.line + 1
                stack.append((value_node, path + (key,)))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                lines[path + (i,)] = item.start_mark.line + 1
                stack.append((item, path + (i,)))


def _check_events(text: str, source: str) -> None:
    """Refuse nesting deeper than ``MAX_YAML_DEPTH`` and aliases that expand past a limit.

    PyYAML's composer and every consumer after it recurse (RecursionError), and an alias
    bomb (each level nine aliases of the one below) expands to billions of nodes for
    pydantic, ``deepcopy`` and JSON. The event stream is flat, so it is read here first:
    the size of each anchored node is counted, and each alias adds the size of its anchor.
    """
    depth = 0
    open_sizes: list[list[Any]] = []  # per open collection: [anchor or None, nodes inside]
    anchors: dict[str, int] = {}
    through_aliases = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        line = event.start_mark.line + 1
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_YAML_DEPTH:
                raise ConfigError(
                    f"{source}:{line}: lists and mappings nest deeper than {MAX_YAML_DEPTH} "
                    "levels; no pointshape file needs that many"
                )
            open_sizes.append([event.anchor, 1])
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1
            anchor, size = open_sizes.pop()
            if anchor is not None:
                anchors[anchor] = size
            if open_sizes:
                open_sizes[-1][1] += size
        elif isinstance(event, yaml.ScalarEvent | yaml.AliasEvent):
            if isinstance(event, yaml.AliasEvent):
                size = anchors.get(event.anchor, 1)
                through_aliases += size
                if through_aliases > MAX_YAML_ALIAS_NODES:
                    raise ConfigError(
                        f"{source}:{line}: aliases (*{event.anchor}) expand to more than "
                        f"{MAX_YAML_ALIAS_NODES:,} values; write the values out or use "
                        "fewer aliases"
                    )
            else:
                size = 1
                if event.anchor is not None:
                    anchors[event.anchor] = 1
            if open_sizes:
                open_sizes[-1][1] += size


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
    loader = None
    try:
        _check_events(text, str(path))
        loader = yaml.SafeLoader(text)  # inside the try: the reader checks characters here
        node = loader.get_single_node()
        if node is None:
            raise ConfigError(f"{path}: empty YAML document")
        lines: Lines = {}
        _walk(node, (), lines, str(path))
        data = loader.construct_document(node)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, max(exc.position, 0)) + 1
        what = (
            f"character #x{exc.character:04x}"
            if isinstance(exc.character, int)
            else f"byte {exc.character!r}"
        )
        raise ConfigError(
            f"{path}:{line}: invalid YAML: unacceptable {what} ({exc.reason}); expected "
            "UTF-8 text without control characters"
        ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{line}: invalid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML: {exc}") from None
    except RecursionError:  # a last guard; _check_events refuses deep nesting first
        raise ConfigError(f"{path}: invalid YAML: nested too deeply") from None
    finally:
        if loader is not None:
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
