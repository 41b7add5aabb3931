"""Frozen, validated configuration records and YAML loading.

Every user-facing spec (perturbations, world specs, mission files, training configs) derives
from :class:`FrozenModel`: immutable, strict about unknown keys, validated at load. Validation
failures become one :class:`~uasnav.errors.ConfigError` that names the file, the key path, the
bad value and what was expected — never a ``KeyError`` deep inside a run.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from uasnav.errors import ConfigError

ModelT = TypeVar("ModelT", bound="FrozenModel")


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


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file, with errors that name the file (and line, when YAML knows it)."""
    file_path = Path(path)
    if not file_path.is_file():
        raise ConfigError(f"config file {str(file_path)!r} does not exist")
    try:
        return yaml.safe_load(file_path.read_text(encoding="utf-8"))
    except yaml.YAMLError as error:
        raise ConfigError(f"{file_path}: not valid YAML: {error}") from None


def load_yaml_model(model: type[ModelT], path: str | Path) -> ModelT:
    """Read and validate a YAML file into ``model``."""
    return validate_mapping(model, read_yaml(path), source=str(path))


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b.c=value`` (value parsed as YAML) into (``["a", "b", "c"]``, value)."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} must look like key.path=value")
    key, _, raw = text.partition("=")
    if not key.strip():
        raise ConfigError(f"override {text!r} has an empty key")
    return key.strip().split("."), yaml.safe_load(raw)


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
    "FrozenModel",
    "apply_overrides",
    "format_validation_error",
    "load_yaml_model",
    "parse_override",
    "read_yaml",
    "validate_mapping",
]
