"""Frozen, validated configuration records and YAML loading.

Every user-facing spec (perturbations, world specs, mission files, training configs) derives
from :class:`FrozenModel`: immutable, strict about unknown keys, validated at load. Validation
failures become one :class:`~uasnav.errors.ConfigError` that names the file, the key path, the
bad value and what was expected — never a ``KeyError`` deep inside a run.

Every YAML document uasnav reads (mission, sweep and world spec files, presets, ``--set``
values) goes through :func:`parse_yaml`, which refuses what a hostile or broken file could do
to the process before any of it is built into Python objects:

* files larger than :data:`MAX_YAML_BYTES` (a 50 MB file took minutes to parse);
* documents that expand to more than :data:`MAX_YAML_NODES` nodes through aliases ("billion
  laughs": a 1 kB file that becomes gigabytes once a consumer copies it), recursive aliases,
  and nesting deeper than :data:`MAX_YAML_DEPTH`;
* duplicate keys in a mapping (YAML says keys are unique; PyYAML silently keeps the last);
* bytes that are not UTF-8 text (binary garbage).

All of these are judged on the event stream (iterative, linear in the file), so a refusal comes
within a fraction of a second, and every error is one line naming the file and the line.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from uasnav.errors import ConfigError

ModelT = TypeVar("ModelT", bound="FrozenModel")

# The largest config file read (1 MiB: the shipped missions and presets are a few kB).
MAX_YAML_BYTES = 1 << 20
# Nodes of a document once every alias is expanded (100 000 nodes parse in about 0.5 s).
MAX_YAML_NODES = 100_000
MAX_YAML_DEPTH = 64

# libyaml's C parser when present (5x faster than the pure-Python one); same semantics.
_BaseLoader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_MERGE_TAG = "tag:yaml.org,2002:merge"


class FrozenModel(BaseModel):
    """Base of all configs: frozen, unknown keys rejected, assignment impossible."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)

    def replaced(self: ModelT, **changes: Any) -> ModelT:
        """A validated copy with some fields changed (``model_copy`` skips validation)."""
        data = self.model_dump()
        data.update(changes)
        return type(self).model_validate(data)


def format_validation_error(error: ValidationError, source: str) -> str:
    """One readable message per problem: ``source: key.path: message (got value)``."""
    lines = []
    for item in error.errors():
        path = ".".join(str(p) for p in item["loc"]) or "<root>"
        kind = item["type"]
        if kind == "extra_forbidden":
            message = f"unknown key {path!r} (misspelt?)"
        elif kind == "missing":
            message = f"missing required key {path!r}"
        else:
            got = repr(item.get("input"))
            # A whole-model check's input is the whole mapping: not worth repeating on one line.
            message = f"{path}: {item['msg']}" + (f" (got {got})" if len(got) <= 80 else "")
        lines.append(f"{source}: {message}")
    return "; ".join(lines)


def validate_mapping(model: type[ModelT], data: Any, *, source: str = "<config>") -> ModelT:
    """Validate a mapping (e.g. parsed YAML or CLI overrides) into ``model``."""
    if isinstance(data, BaseModel):
        data = data.model_dump()
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping of keys to values, got {type(data).__name__}")
    try:
        return model.model_validate(dict(data))
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, source)) from None


# --- YAML --------------------------------------------------------------------------------------


class _YamlRefused(yaml.MarkedYAMLError):
    """A document this loader refuses (duplicate key, alias bomb, too deep)."""


class _StrictLoader(_BaseLoader):  # type: ignore[valid-type,misc]
    """The safe loader, refusing duplicate keys (merge keys ``<<`` may still be overridden)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first_line: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == _MERGE_TAG or not isinstance(key_node, yaml.ScalarNode):
                continue
            key = self.construct_object(key_node)  # a scalar: always hashable
            if key in first_line:
                raise _YamlRefused(
                    problem=f"duplicate key {key!r} (first at line {first_line[key]}); keys must be unique",
                    problem_mark=key_node.start_mark,
                )
            first_line[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)  # type: ignore[no-any-return]


def _check_expansion(text: str) -> None:
    """Refuse alias bombs, recursive aliases and deep nesting, judged on the event stream.

    Each node counts 1 plus its children; an alias counts the whole (expanded) size of the
    node it names, which is what a consumer that copies or serialises the data will build.
    """
    sizes: dict[str, int] = {}  # anchor -> expanded size of its node
    stack: list[list[Any]] = []  # open collections: [anchor, size so far]
    total = 0

    def add(size: int, mark: Any) -> None:  # marks: yaml.Mark (or the C parser's Mark)
        nonlocal total
        if stack:
            stack[-1][1] += size
        else:
            total += size
        if total + sum(frame[1] for frame in stack) > MAX_YAML_NODES:
            raise _YamlRefused(
                problem=(
                    f"the document expands to more than {MAX_YAML_NODES} nodes through aliases "
                    "(a YAML alias bomb?)"
                ),
                problem_mark=mark,
            )

    for event in yaml.parse(text, Loader=_BaseLoader):
        if isinstance(event, yaml.AliasEvent):
            if event.anchor not in sizes:
                problem = (
                    f"alias *{event.anchor} refers to a node that contains it (recursive alias)"
                    if any(frame[0] == event.anchor for frame in stack)
                    else f"alias *{event.anchor} is not defined"
                )
                raise _YamlRefused(problem=problem, problem_mark=_mark(event))
            add(sizes[event.anchor], _mark(event))
        elif isinstance(event, yaml.ScalarEvent):
            if event.anchor is not None:
                sizes[event.anchor] = 1
            add(1, _mark(event))
        elif isinstance(event, yaml.CollectionStartEvent):
            stack.append([event.anchor, 1])
            if len(stack) > MAX_YAML_DEPTH:
                raise _YamlRefused(
                    problem=f"nesting deeper than {MAX_YAML_DEPTH} levels", problem_mark=_mark(event)
                )
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, size = stack.pop()
            if anchor is not None:
                sizes[anchor] = size
            add(size, _mark(event))


def _mark(event: yaml.Event) -> Any:
    return event.start_mark  # a yaml.Mark, or the C parser's equivalent (same fields)


def yaml_error_text(error: yaml.YAMLError) -> str:
    """A YAML error as one line: ``line L, column C: what is wrong``."""
    if isinstance(error, yaml.MarkedYAMLError):
        mark = error.problem_mark or error.context_mark
        parts = [p for p in (error.context, error.problem) if p]
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        return where + (", ".join(parts) or "invalid YAML")
    if isinstance(error, yaml.reader.ReaderError):
        character = error.character
        code = character if isinstance(character, int) else ord(str(character)[:1] or "?")
        return f"character {error.position}: unacceptable character U+{code:04X} ({error.reason})"
    return " ".join(str(error).split())


def parse_yaml(text: str, *, source: str) -> Any:
    """Parse one YAML document with the limits of the module docstring (errors name ``source``)."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(
            f"{source}: {len(text)} characters of YAML, more than the {MAX_YAML_BYTES} a uasnav "
            "config may hold"
        )
    try:
        _check_expansion(text)
        loader = _StrictLoader(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as error:
        raise ConfigError(f"{source}: not valid YAML: {yaml_error_text(error)}") from None
    except RecursionError:  # pragma: no cover - the depth limit above comes first
        raise ConfigError(f"{source}: not valid YAML: nested too deeply") from None


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file, with errors that name the file (and line, when YAML knows it)."""
    file_path = Path(path)
    if not file_path.exists():
        raise ConfigError(f"config file {str(file_path)!r} does not exist")
    if not file_path.is_file():
        raise ConfigError(f"config file {str(file_path)!r} is not a regular file")
    try:
        with file_path.open("rb") as handle:
            data = handle.read(MAX_YAML_BYTES + 1)  # bounded even if the file grows meanwhile
    except OSError as error:
        raise ConfigError(f"config file {str(file_path)!r} cannot be read: {error.strerror}") from None
    if len(data) > MAX_YAML_BYTES:
        size = file_path.stat().st_size
        raise ConfigError(
            f"{file_path}: {size} bytes, larger than the {MAX_YAML_BYTES} bytes (1 MiB) a uasnav "
            "config file may be; is this the right file?"
        )
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{file_path}: not a text file: byte 0x{data[error.start]:02x} at offset {error.start} "
            "is not UTF-8 (a YAML config is UTF-8 text)"
        ) from None
    return parse_yaml(text, source=str(file_path))


def load_yaml_model(model: type[ModelT], path: str | Path) -> ModelT:
    """Read and validate a YAML file into ``model``."""
    return validate_mapping(model, read_yaml(path), source=str(path))


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b.c=value`` (value parsed as YAML) into (``["a", "b", "c"]``, value)."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} must look like key.path=value")
    key, _, raw = text.partition("=")
    keys = [part.strip() for part in key.split(".")]
    if not key.strip() or not all(keys):
        raise ConfigError(f"override {text!r} has an empty key (write key.path=value, e.g. altitude_m=50)")
    try:
        value = parse_yaml(raw, source=f"override {text!r}")
    except ConfigError as error:
        raise ConfigError(f"{error}; quote the value if it is meant as a string") from None
    return keys, value


def apply_overrides(data: Mapping[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Copy of ``data`` with ``key.path=value`` overrides applied (validated later by the model)."""
    result: dict[str, Any] = _deep_copy(data)
    for text in overrides:
        keys, value = parse_override(text)
        node = result
        for key in keys[:-1]:
            child = node.get(key)
            if not isinstance(child, dict):
                child = {}
                node[key] = child
            node = child
        node[keys[-1]] = value
    return result


def _deep_copy(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy(v) if isinstance(v, Mapping) else v for k, v in data.items()}


__all__ = [
    "MAX_YAML_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "FrozenModel",
    "apply_overrides",
    "format_validation_error",
    "load_yaml_model",
    "parse_override",
    "parse_yaml",
    "read_yaml",
    "validate_mapping",
    "yaml_error_text",
]
