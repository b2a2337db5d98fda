"""Configuration helpers: strict pydantic models and YAML in and out.

Every config model in ctma derives from :class:`StrictModel` (``extra="forbid"``), so a misspelt key is an
error that names the key and the allowed ones instead of being silently ignored.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar, get_args

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the field and what is allowed."""


class StrictModel(BaseModel):
    """Base of all ctma config models: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def format_validation_error(error: ValidationError, model: type[BaseModel]) -> str:
    """Turn a pydantic error into one readable line per problem, naming each field and the allowed keys."""
    lines = [f"invalid {model.__name__}:"]
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"]) or "(root)"
        message = item["msg"]
        if item["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, item["loc"][:-1])
            message = f"unknown field; allowed fields: {', '.join(allowed)}" if allowed else "unknown field"
        lines.append(f"  {where}: {message}")
    return "\n".join(lines)


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The field names of the (nested) model at ``loc``; empty when it cannot be resolved."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            # A list index (``followers.0.nme``): step into the list's item model.
            current = _item_model(current)
            continue
        current = _item_model(current)
        if current is None:
            return []
        field = current.model_fields.get(str(part))
        if field is None:
            return []
        current = field.annotation
    current = _item_model(current)
    return sorted(current.model_fields) if current is not None else []


def _item_model(annotation: Any) -> type[BaseModel] | None:
    """The model an annotation holds: itself, or the one model inside ``list[M]``, ``M | None`` and such."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    models = {m for m in map(_item_model, get_args(annotation)) if m is not None}
    return models.pop() if len(models) == 1 else None


def build(model: type[M], data: dict[str, Any] | None = None, **overrides: Any) -> M:
    """Validate ``data`` updated by ``overrides`` into ``model``, raising :class:`ConfigError` on bad input."""
    merged = {**(data or {}), **overrides}
    try:
        return model.model_validate(merged)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, model)) from None


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``.

    Raises:
        ConfigError: If the file is missing, is not valid YAML, or does not hold a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"config file {str(path)!r} is not valid YAML: {error}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a mapping, got {type(data).__name__}")
    return data


def load_config(model: type[M], path: str | Path, overrides: list[str] | None = None) -> M:
    """Load ``model`` from a YAML file, applying ``key.sub=value`` overrides (values parsed as YAML)."""
    data = load_yaml(path)
    for item in overrides or []:
        apply_override(data, item)
    return build(model, data)


def apply_override(data: dict[str, Any], item: str) -> None:
    """Apply one ``dotted.key=value`` override to ``data`` in place (the value is parsed as YAML).

    Raises:
        ConfigError: If the override is not of the form ``key=value``.
    """
    if "=" not in item:
        raise ConfigError(f"override {item!r} must look like key=value (e.g. learn.lr=0.001)")
    key, raw = item.split("=", 1)
    if not key:
        raise ConfigError(f"override {item!r} has an empty key")
    value = yaml.safe_load(raw) if raw else None
    node: Any = data
    parts = key.split(".")
    for part in parts[:-1]:
        if isinstance(node, list):
            node = node[_list_index(node, part, item)]
            continue
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, (dict, list)):
            raise ConfigError(f"override {item!r}: {part!r} is not a mapping or a list")
        node = child
    if isinstance(node, list):
        node[_list_index(node, parts[-1], item)] = value
    else:
        node[parts[-1]] = value


def _list_index(items: list[Any], part: str, item: str) -> int:
    """The list index named by ``part`` in an override (``followers.0.params.episodes=5``)."""
    if not part.lstrip("-").isdigit() or not -len(items) <= int(part) < len(items):
        raise ConfigError(f"override {item!r}: {part!r} is not an index of a list of {len(items)} items")
    return int(part)


def dump_yaml(model: BaseModel) -> str:
    """Serialise a config model to YAML (JSON-compatible values, stable key order)."""
    return yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False)
