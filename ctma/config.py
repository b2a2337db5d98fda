"""Configuration helpers: strict pydantic models and YAML in and out.

Every config model in ctma derives from :class:`StrictModel` (``extra="forbid"``), so a misspelt key is an
error that names the key and the allowed ones instead of being silently ignored. Booleans are kept apart from
numbers both ways: ``episodes: true`` is an error, not 1, and ``tensorboard: 1`` is an error, not ``true``.
"""

from __future__ import annotations

import copy as copy_module
import types
import typing
import unicodedata
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar, Union, get_args, get_origin

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

M = TypeVar("M", bound=BaseModel)

MAX_NAME_CHARS = 64
"""The longest safe name, in characters (see :func:`check_safe_name`)."""
MAX_NAME_BYTES = 128
"""The longest safe name, in bytes of UTF-8 (file systems allow 255 for a whole file name)."""
MAX_YAML_DEPTH = 64
"""The deepest nesting of mappings and lists a YAML config may have (ctma's own configs need under 10)."""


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
        # Not strict: a tuple of the wrong length is pydantic's to report, with the field's name.
        pairs = zip(item_types, value, strict=False)
        return next((p for t, v in pairs if (p := _bool_mismatch(t, v)) is not None), None)
    if origin is dict and isinstance(value, dict):
        key_value = get_args(annotation)
        if len(key_value) != 2:
            return None
        return next((p for v in value.values() if (p := _bool_mismatch(key_value[1], v)) is not None), None)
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
        # A field typed by a validator (e.g. "any registered game") may name the model whose keys it takes.
        for marker in field.metadata:
            if callable(getattr(marker, "keys_model", None)):
                current = marker.keys_model()
    current = _item_model(current)
    return sorted(current.model_fields) if current is not None else []


def _item_model(annotation: Any) -> type[BaseModel] | None:
    """The model an annotation holds: itself, or the one model inside ``list[M]``, ``M | None`` and such."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    models = {m for m in map(_item_model, get_args(annotation)) if m is not None}
    return models.pop() if len(models) == 1 else None


def build(
    model: type[M],
    data: Mapping[str, Any] | None = None,
    *,
    context: Mapping[str, Any] | None = None,
    **overrides: Any,
) -> M:
    """Validate ``data`` updated by ``overrides`` into ``model``, raising :class:`ConfigError` on bad input.

    Args:
        model: The config model.
        data: Its fields (``None``: all defaults).
        context: Passed to the validators as pydantic's validation context (e.g. ``config_dir``, see
            :func:`load_config`).
        **overrides: Fields that replace those of ``data``.
    """
    merged = {**(data or {}), **overrides}
    try:
        return model.model_validate(merged, context=dict(context) if context is not None else None)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, model)) from None


def coerce(
    model: type[M],
    value: M | Mapping[str, Any] | None,
    *,
    what: str | None = None,
    also: Sequence[str] = (),
    copy: bool = False,
    **overrides: Any,
) -> M:
    """The config ``value`` as a ``model``: what every ``config: X | Mapping | None`` argument goes through.

    ``None`` gives the defaults, a mapping is validated, and an instance of ``model`` is returned as it is
    (validated anew only when ``overrides`` replace some of its fields, or ``copy`` asks for an own copy).

    Args:
        model: The config model.
        value: An instance of ``model``, a mapping of its fields, or ``None``.
        what: How error messages name the value (default: ``model``'s name).
        also: Other accepted forms the caller handles before calling, named in the wrong-type error
            (e.g. ``("a preset name",)``).
        copy: Return a fresh, validated copy of an instance instead of the instance itself.
        **overrides: Fields that replace those of ``value``.

    Returns:
        The validated config.

    Raises:
        ConfigError: If ``value`` is of another type (naming the accepted forms) or a field is invalid (naming
            the field and, for an unknown one, the allowed fields).

    Example:
        >>> coerce(CultureConfig, {"id": "pacifist"})                      # doctest: +SKIP
        CultureConfig(id='pacifist', params={})
    """
    name = what or model.__qualname__
    if isinstance(value, model):
        if not overrides and not copy:
            return value
        data: Mapping[str, Any] = value.model_dump()
    elif value is None:
        data = {}
    elif isinstance(value, Mapping):
        data = value
    elif isinstance(value, BaseModel):
        raise ConfigError(f"{name} takes a {model.__qualname__}, got {type(value).__name__}")
    else:
        forms = ", ".join([f"a {model.__qualname__}", *also])
        raise ConfigError(f"{name} must be {forms} or a mapping of its fields, got {value!r}")
    return build(model, data, **overrides)


def check_safe_name(name: Any, what: str | None = None) -> str:
    """``name`` if it can name a file or directory of ctma's (a role, run, team or tensor file), else raise.

    The one safe-name rule: a string of 1 to :data:`MAX_NAME_CHARS` characters (at most :data:`MAX_NAME_BYTES`
    bytes of UTF-8) with no path separator (``/``, ``\\``), no control or other invisible format character
    (newlines, tabs, NUL), no leading or trailing white space, and not starting with ``.`` (so neither ``.``,
    ``..`` nor a hidden file). A name that passes stays one entry inside the directory it is joined to.

    Args:
        name: The name to check.
        what: How the message names it (e.g. ``"team name"``); a config field's error already names its key.

    Raises:
        ValueError: Naming ``what``, the value and what is allowed.
    """
    rule = (
        f"use 1-{MAX_NAME_CHARS} characters without '/', '\\', control characters or surrounding spaces, "
        "not starting with '.'"
    )
    if not isinstance(name, str):
        raise ValueError(f"{what or 'a name'} must be a string, got {name!r}")
    problem = _name_problem(name)
    if problem is not None:
        shown = name if len(name) <= 80 else name[:40] + "..." + name[-20:]
        raise ValueError(f"{what + ' ' if what else ''}{shown!r} is not a safe name ({problem}); {rule}")
    return name


def _name_problem(name: str) -> str | None:
    """What breaks the safe-name rule in ``name`` (None when nothing does)."""
    if not name:
        return "it is empty"
    if len(name) > MAX_NAME_CHARS or len(name.encode("utf-8")) > MAX_NAME_BYTES:
        return f"it has {len(name)} characters"
    if "/" in name or "\\" in name:
        return "it holds a path separator"
    if any(unicodedata.category(c).startswith("C") for c in name):
        return "it holds a control character"
    if name != name.strip():
        return "it starts or ends with white space"
    if name.startswith("."):
        return "it starts with '.'"
    return None


SafeName = Annotated[str, AfterValidator(check_safe_name)]
"""A config field that names a file or directory: validated by :func:`check_safe_name`."""


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses duplicate keys (naming both lines) and nesting deeper than
    :data:`MAX_YAML_DEPTH` (before Python's recursion limit is near)."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise yaml.constructor.ConstructorError(
                    None, None, f"nested deeper than {MAX_YAML_DEPTH} levels", mark
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            # The keys as written (before merging ``<<: *anchor``, whose keys a written one may override).
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # an unhashable key: the base class reports it
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        None, None,
                        f"duplicate key {key!r} (first on line {first.start_mark.line + 1}, again on line "
                        f"{key_node.start_mark.line + 1}; give each key once)",
                        key_node.start_mark,
                    )
                seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str) -> Any:
    """Parse YAML text safely (no Python tags), refusing duplicate keys and too deep nesting.

    Raises:
        yaml.YAMLError: For invalid YAML, a duplicate key (naming both lines) or nesting deeper than
            :data:`MAX_YAML_DEPTH`.
    """
    loader = _StrictLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path`` (:func:`parse_yaml`'s rules: no duplicate keys, bounded nesting).

    Raises:
        ConfigError: If the file is missing, is not valid YAML, or does not hold a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = parse_yaml(path.read_text(encoding="utf-8"))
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


def load_config(
    model: type[M], source: str | Path | Mapping[str, Any], overrides: Sequence[str] | None = None
) -> M:
    """Load a config: the one way ctma reads a YAML config file (``ctma run``, ``ctma train``, the examples).

    Args:
        model: The config model, e.g. :class:`~ctma.pipeline.PipelineConfig` or
            :class:`~ctma.training.config.TrainConfig`.
        source: A YAML file holding a mapping, or the mapping itself (e.g. a preset's fields; it is not
            changed).
        overrides: ``dotted.key=value`` items applied in order (values parsed as YAML), as ``--set`` gives them.

    Returns:
        The validated config. When ``source`` is a file, the validators see its folder as the validation
        context's ``config_dir``: a game's relative ``map`` path, for one, is read relative to the file.

    Raises:
        ConfigError: For a missing, unreadable or empty file, a malformed override or an invalid field, naming
            the file, the override or the field.

    Example:
        >>> config = load_config(PipelineConfig, "team.yaml", ["seed=3"])    # doctest: +SKIP
    """
    if isinstance(source, Mapping):
        data, context = copy_module.deepcopy(dict(source)), None
    else:
        data, context = load_yaml(source), {CONFIG_DIR: Path(source).parent}
    for item in overrides or ():
        apply_override(data, item)
    return build(model, data, context=context)


CONFIG_DIR = "config_dir"
"""The validation-context key holding the folder of the config file being loaded (see :func:`load_config`)."""


def config_dir(info: ValidationInfo) -> Path | None:
    """The folder of the config file being validated, or ``None`` outside :func:`load_config` (for validators)."""
    context = info.context
    if isinstance(context, Mapping) and isinstance(context.get(CONFIG_DIR), Path):
        return context[CONFIG_DIR]
    return None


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
        value = parse_yaml(raw) if raw else None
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


def field_like(model: type[BaseModel], name: str, default: Any, description: str | None = None) -> Any:
    """A field declared as ``model.name`` is (its type's constraints), with another default: a section that
    passes a value on to ``model`` declares it once, where ``model`` does.

    Example:
        >>> class Baseline(StrictModel):                                        # doctest: +SKIP
        ...     episodes: int = field_like(TrainConfig, "episodes", 300)
    """
    from pydantic.fields import FieldInfo

    field = model.model_fields[name]
    return FieldInfo.merge_field_infos(field, default=default, description=description or field.description)


def check_like(model: type[BaseModel], name: str, value: Any) -> Any:
    """Validate ``value`` by ``model``'s rules for field ``name`` (its validators included); return it as given.

    Raises:
        ValueError: With ``model``'s message (for use in a field validator).
    """
    try:
        model.__pydantic_validator__.validate_assignment(model.model_construct(), name, value)
    except ValidationError as error:
        raise ValueError(error.errors()[0]["msg"].removeprefix("Value error, ")) from None
    return value
