"""Configuration helpers: strict pydantic models and YAML in and out.

Every config model in ctma derives from :class:`StrictModel` (``extra="forbid"``), so a misspelt key is an
error that names the key and the allowed ones instead of being silently ignored. Booleans are kept apart from
numbers both ways: ``episodes: true`` is an error, not 1, and ``tensorboard: 1`` is an error, not ``true``.
"""

from __future__ import annotations

import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar, Union, get_args, get_origin

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the field and what is allowed."""


class StrictModel(BaseModel):
    """Base of all ctma config models: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_number_confusion(cls, value: Any, info: ValidationInfo) -> Any:
        # pydantic's lax mode reads True as 1 and 1 as True; in a config either is almost surely a mistake.
        field = cls.model_fields.get(info.field_name or "")
        if field is not None:
            problem = _bool_mismatch(field.annotation, value)
            if problem is not None:
                raise ValueError(problem)
        return value


def _bool_mismatch(annotation: Any, value: Any) -> str | None:
    """Why ``value`` confuses booleans and numbers for ``annotation`` (None when it does not)."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return _bool_mismatch(get_args(annotation)[0], value)
    if origin in (Union, types.UnionType):
        members = get_args(annotation)
        if isinstance(value, bool):
            if any(_admits_bool(m) for m in members):
                return None
            return next((p for m in members if (p := _bool_mismatch(m, value)) is not None), None)
        problems = [_bool_mismatch(m, value) for m in members]
        return problems[0] if problems and all(p is not None for p in problems) else None
    if annotation is bool:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, str, np.number)):
            return None
        return f"expected true or false, got {value!r}"
    if annotation in (int, float):
        if isinstance(value, (bool, np.bool_)):
            kind = "an integer" if annotation is int else "a number"
            return f"expected {kind}, got the boolean {str(bool(value)).lower()}"
        return None
    if origin in (list, tuple, set, frozenset) and isinstance(value, (list, tuple)):
        args = [a for a in get_args(annotation) if a is not Ellipsis]
        if not args:
            return None
        item_types = args * len(value) if origin is not tuple or len(args) == 1 else args
        return next((p for t, v in zip(item_types, value) if (p := _bool_mismatch(t, v)) is not None), None)
    if origin is dict and isinstance(value, dict):
        args = get_args(annotation)
        if len(args) != 2:
            return None
        return next((p for v in value.values() if (p := _bool_mismatch(args[1], v)) is not None), None)
    return None


def _admits_bool(annotation: Any) -> bool:
    """Whether a boolean is a meant value of ``annotation`` (bool, Any, or a Literal holding one)."""
    if annotation in (bool, Any, object) or isinstance(annotation, typing.TypeVar):
        return True
    origin = get_origin(annotation)
    if origin is Annotated:
        return _admits_bool(get_args(annotation)[0])
    if origin is Literal:
        return any(isinstance(a, bool) for a in get_args(annotation))
    return False


def format_validation_error(error: ValidationError, model: type[BaseModel]) -> str:
    """Turn a pydantic error into one readable line per problem, naming each field and the allowed keys."""
    lines = [f"invalid {model.__name__}:"]
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"]) or "(root)"
        message = item["msg"]
        if item["type"] == "value_error":
            message = message.removeprefix("Value error, ")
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
        with path.open(encoding="utf-8") as handle:
            data = yaml.safe_load(handle)
    except yaml.YAMLError as error:
        raise ConfigError(f"config file {str(path)!r} is not valid YAML: {yaml_problem(error)}") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"config file {str(path)!r} is not UTF-8 text ({error.reason})") from None
    if data is None or data == {}:
        # An empty file is far more likely a wrong path or an unsaved editor buffer than a wish for defaults.
        raise ConfigError(
            f"config file {str(path)!r} is empty (or holds only comments); write the config's fields into it "
            "(an empty mapping `{}` is not accepted either)"
        )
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
    try:
        value = yaml.safe_load(raw) if raw else None
    except yaml.YAMLError as error:
        raise ConfigError(f"override {item!r}: the value is not valid YAML: {yaml_problem(error)}") from None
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


def yaml_problem(error: yaml.YAMLError) -> str:
    """A one-line description of a YAML error: where (line, column) and what."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    context = getattr(error, "context", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return f"{where}{problem}" + (f" ({context})" if context else "")


def dump_yaml(model: BaseModel) -> str:
    """Serialise a config model to YAML (JSON-compatible values, stable key order)."""
    return yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False)
