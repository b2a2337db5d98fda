"""A family of Crossing game variants: where the rich pile lies, how big it is, and what stands in the way.

The strategist (CTMA step 4) is trained and evaluated on many games at once, so that no fixed choice of leader
trajectory is right everywhere: the rich pile may lie east (the paper's food_d37), south-east, north-east, in
the middle or next to the spawn, it may be small or absent, the small pile may move or grow, and the rich pile
may sit in a walled enclosure with one opening or behind a wall that spans the map but for one gap.

A variant is described by a :class:`VariantSpec` (kind, parameters, seed) and made into a :class:`Variant`
(map text plus metadata) by :func:`make_variant`. Every parameter left out of ``parameters`` is drawn from
``seed`` (:data:`DRAWN_PARAMETERS` lists the ranges); the map size is the exception, it defaults to 60 x 20
and is never drawn. :attr:`Variant.parameters` holds every value actually used, so ``VariantSpec(kind=v.kind,
parameters=v.parameters)`` remakes the same map from any seed.

Kinds:

* ``"food_d37"`` — the paper's map, unchanged (no parameters). Its rich region is the paper's crossed region,
  map x >= 31: ``((31, 0), (29, 20))``.
* ``"rich_pile"`` — a diamond-shaped rich pile (radius r holds 2r(r+1)+1 apples: r = 2 is food_d37's 13) at a
  :data:`Place`, plus the small pile (a rectangle of apples).
* ``"no_rich_pile"`` — the small pile only; :attr:`Variant.rich_region` is ``None``.
* ``"walled_pile"`` — a rich pile inside a wall ring with one opening (``opening`` side, ``opening_width``
  cells), one free cell between the apples and the walls.
* ``"barrier"`` — a rich pile east of a wall column ``wall_x`` that spans the map from north to south except a
  gap of ``gap_height`` cells at ``gap_y``: the team must detour through the gap.

Every map keeps row 0, x 0..9 (the default spawn points of 10 agents) free of walls and apples, has every
apple reachable from the spawn, and is valid for :class:`~ctma.games.crossing.config.CrossingConfig`. The rich
region of a generated variant is the bounding box of the rich pile's apples (any region holding the rich pile
and no small-pile apple gives the same "crossed" metric).

Example:
    >>> v = make_variant(VariantSpec(kind="walled_pile", parameters={"place": "east"}, seed=3))
    >>> config = v.config()                                # a CrossingConfig on the variant's map
    >>> family = variant_family(["food_d37", "near_spawn", "walled_east"])
    >>> drawn = variant_family(8, seed=0)                  # 8 variants, kinds and parameters drawn
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np
from pydantic import Field, ValidationError, field_validator

from ctma.config import ConfigError, StrictModel, coerce, format_validation_error
from ctma.games.crossing.config import PAPER_CROSSED_REGION, CrossingConfig, Zone
from ctma.seeding import derive_seed, numpy_rng
from ctma.sims.grid import APPLE, EMPTY, WALL, load_map, reachable

VariantKind = Literal["food_d37", "rich_pile", "no_rich_pile", "walled_pile", "barrier"]
Place = Literal["east", "south_east", "north_east", "middle", "near_spawn", "south_west"]
Side = Literal["west", "north", "south", "east"]

KINDS: tuple[str, ...] = get_args(VariantKind)
PLACES: tuple[str, ...] = get_args(Place)
SIDES: tuple[str, ...] = get_args(Side)

FOOD_D37_RICH_REGION: Zone = PAPER_CROSSED_REGION
"""The paper's crossed region on food_d37: every cell with map x >= 31."""

SPAWN_ROW_CELLS = 10
"""Row 0, x 0..SPAWN_ROW_CELLS-1 stays free: the default spawn points of the paper's 10 agents."""

DRAWN_PARAMETERS: dict[str, str] = {
    "place": "uniform over the places allowed for the kind (barrier: east, south_east, north_east, middle)",
    "radius": "uniform in 1..3",
    "offset": "each axis uniform in -2..2 (clipped so the pile stays on the map and off row 0)",
    "small_pile": "north-west apple: x uniform in 10..20, y uniform in 2..min(9, height - 3)",
    "small_size": "(length, rows): length from {1, 3, 5}, rows from {1, 1, 2}",
    "opening": "uniform over the enclosure's sides that do not lie on the map border",
    "opening_width": "uniform in 1..3",
    "wall_x": "uniform between the small pile (2 cells east of it) and the rich pile (2 cells west of it)",
    "gap_y": "uniform over the rows that keep the whole gap on the map",
    "gap_height": "uniform in 1..3",
}
"""How each parameter left out of :attr:`VariantSpec.parameters` is drawn from the spec's seed."""

# Free cells kept between the small pile and the rich pile's bounding box (more around an enclosure: its ring
# and the cell outside it).
_KEEP_OUT = {"rich_pile": 2, "barrier": 2, "walled_pile": 3, "no_rich_pile": 0}
_BARRIER_PLACES: tuple[str, ...] = ("east", "south_east", "north_east", "middle")
_MAX_DRAWS = 200


class VariantError(ConfigError):
    """A variant's parameters are invalid or produce an invalid map; the message says which and why."""


class VariantSpec(StrictModel):
    """What to generate: a kind, its parameters (any left out are drawn from ``seed``), and the seed.

    Attributes:
        kind: One of :data:`KINDS`.
        parameters: Kind-specific parameters (see the module docstring and :data:`DRAWN_PARAMETERS`).
        seed: Root seed of the draws; irrelevant when every parameter is given.
    """

    kind: VariantKind = "food_d37"
    parameters: dict[str, Any] = Field(default_factory=dict)
    seed: int = Field(0, ge=0)


# ------------------------------------------------------------------------------------------------- parameters


class _LayoutParams(StrictModel):
    """Parameters shared by the generated kinds: the map size and the small pile."""

    width: int = Field(60, ge=24, le=256, description="map columns (not drawn)")
    height: int = Field(20, ge=12, le=256, description="map rows (not drawn)")
    small_pile: tuple[int, int] | None = Field(None, description="north-west apple (x, y) of the small pile")
    small_size: tuple[int, int] | None = Field(None, description="small pile (length along x, rows along y)")

    @field_validator("small_size")
    @classmethod
    def _positive_size(cls, size: tuple[int, int] | None) -> tuple[int, int] | None:
        if size is not None and not (1 <= size[0] <= 20 and 1 <= size[1] <= 5):
            raise ValueError(f"small_size (length, rows) must have length 1..20 and rows 1..5, got {size}")
        return size


class _RichPileParams(_LayoutParams):
    place: Place | None = Field(None, description="where the rich pile lies")
    radius: int | None = Field(None, ge=0, le=3, description="diamond radius: 2r(r+1)+1 apples")
    offset: tuple[int, int] | None = Field(
        None, description="shift (dx, dy) of the pile from the place's anchor"
    )


class _WalledParams(_RichPileParams):
    opening: Side | None = Field(None, description="the side of the enclosure with the opening")
    opening_width: int | None = Field(None, ge=1, le=5, description="cells in the opening")


class _BarrierParams(_RichPileParams):
    wall_x: int | None = Field(None, description="the barrier's column")
    gap_y: int | None = Field(None, ge=0, description="the gap's first row")
    gap_height: int | None = Field(None, ge=1, le=5, description="rows in the gap")


class _FoodD37Params(StrictModel):
    """food_d37 takes no parameters."""


_PARAM_MODELS: dict[str, type[StrictModel]] = {
    "food_d37": _FoodD37Params,
    "rich_pile": _RichPileParams,
    "no_rich_pile": _LayoutParams,
    "walled_pile": _WalledParams,
    "barrier": _BarrierParams,
}


# ------------------------------------------------------------------------------------------------- the result


@dataclass(frozen=True)
class Variant:
    """A generated Crossing game: map text and what the metrics and the strategist need to know about it.

    Attributes:
        name: A label: the preset's name, ``"food_d37"``, or ``"<kind>-<place>-<6 hex digits of the map>"``.
        kind: The variant kind.
        map_text: The ASCII map (see :mod:`ctma.sims.grid`).
        rich_region: A zone ((x, y), (w, h)) covering the rich pile, used as the "crossed" region of the
            metrics; ``None`` when there is no rich pile.
        parameters: Every parameter value used (drawn ones included); remakes the map from any seed.
        seed: The spec's seed.
        rich_apples: Apple cells (x, y) of the rich pile.
        small_apples: Apple cells (x, y) of the small pile.
    """

    name: str
    kind: str
    map_text: str
    rich_region: Zone | None
    parameters: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    rich_apples: tuple[tuple[int, int], ...] = ()
    small_apples: tuple[tuple[int, int], ...] = ()

    @property
    def spec(self) -> VariantSpec:
        """A spec that remakes this variant exactly (every parameter explicit)."""
        return VariantSpec(kind=self.kind, parameters=dict(self.parameters), seed=self.seed)  # type: ignore[arg-type]

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the map."""
        lines = self.map_text.splitlines()
        return len(lines[0]), len(lines)

    def config(self, **overrides: Any) -> CrossingConfig:
        """A :class:`CrossingConfig` on this variant's map, with other fields from ``overrides``."""
        return CrossingConfig(map=self.map_text, **overrides)


# ---------------------------------------------------------------------------------------------------- presets

NAMED_VARIANTS: dict[str, VariantSpec] = {
    "food_d37": VariantSpec(kind="food_d37"),
    **{
        place: VariantSpec(
            kind="rich_pile",
            parameters={
                "place": place,
                "radius": 2,
                "offset": (0, 0),
                "small_pile": (14, 5),
                "small_size": (3, 1),
            },
        )
        for place in ("south_east", "north_east", "middle", "near_spawn", "south_west")
    },
    "sparse_east": VariantSpec(
        kind="rich_pile",
        parameters={
            "place": "east",
            "radius": 1,
            "offset": (0, 0),
            "small_pile": (14, 5),
            "small_size": (3, 1),
        },
    ),
    "big_small_pile": VariantSpec(
        kind="rich_pile",
        parameters={
            "place": "east",
            "radius": 1,
            "offset": (0, 0),
            "small_pile": (13, 5),
            "small_size": (5, 2),
        },
    ),
    "moved_small_pile": VariantSpec(
        kind="rich_pile",
        parameters={
            "place": "east",
            "radius": 2,
            "offset": (0, 0),
            "small_pile": (12, 13),
            "small_size": (3, 1),
        },
    ),
    "no_rich": VariantSpec(kind="no_rich_pile", parameters={"small_pile": (14, 5), "small_size": (3, 1)}),
    "walled_east": VariantSpec(
        kind="walled_pile",
        parameters={
            "place": "east",
            "radius": 2,
            "offset": (0, 0),
            "small_pile": (14, 5),
            "small_size": (3, 1),
            "opening": "west",
            "opening_width": 1,
        },
    ),
    "walled_south_east": VariantSpec(
        kind="walled_pile",
        parameters={
            "place": "south_east",
            "radius": 2,
            "offset": (0, 0),
            "small_pile": (14, 5),
            "small_size": (3, 1),
            "opening": "north",
            "opening_width": 2,
        },
    ),
    "barrier_east": VariantSpec(
        kind="barrier",
        parameters={
            "place": "east",
            "radius": 2,
            "offset": (0, 0),
            "small_pile": (14, 5),
            "small_size": (3, 1),
            "wall_x": 30,
            "gap_y": 16,
            "gap_height": 2,
        },
    ),
}
"""Fully specified variants by name; :func:`variant_family` accepts these names."""

SHIPPED_VARIANTS: tuple[str, ...] = ("near_spawn", "walled_east", "barrier_east")
"""Presets also shipped as map files ``maps/variant_<name>.txt`` (``load_map("variant_<name>")``)."""


# ------------------------------------------------------------------------------------------------- public API


def make_variant(spec: VariantSpec | str | dict[str, Any]) -> Variant:
    """Generate one variant.

    Args:
        spec: A :class:`VariantSpec`, a preset name from :data:`NAMED_VARIANTS`, or a mapping with the spec's
            fields.

    Returns:
        The :class:`Variant`; the same spec always gives the same variant.

    Raises:
        VariantError: For an unknown preset, kind or parameter, a value out of range, or parameters that
            produce an invalid map (piles overlapping or off the map, a blocked spawn row, unreachable food).
    """
    name: str | None = None
    if isinstance(spec, str):
        if spec not in NAMED_VARIANTS:
            raise VariantError(f"unknown variant {spec!r}; named variants: {', '.join(NAMED_VARIANTS)}")
        name, spec = spec, NAMED_VARIANTS[spec]
    else:
        try:
            spec = coerce(VariantSpec, spec, what="a variant spec", also=("a preset name",))
        except ConfigError as error:
            raise VariantError(str(error)) from None

    if spec.kind == "food_d37":
        _params(spec)  # rejects parameters: food_d37 takes none
        return _food_d37(spec.seed)
    variant = _generate(spec)
    if name is not None:
        variant = Variant(
            name=name,
            kind=variant.kind,
            map_text=variant.map_text,
            rich_region=variant.rich_region,
            parameters=variant.parameters,
            seed=variant.seed,
            rich_apples=variant.rich_apples,
            small_apples=variant.small_apples,
        )
    return variant


def variant_family(names_or_count: int | Sequence[str | VariantSpec], seed: int = 0) -> list[Variant]:
    """A list of variants: named presets and specs, or ``count`` variants drawn from ``seed``.

    Args:
        names_or_count: Either a sequence of preset names (:data:`NAMED_VARIANTS`) and/or
            :class:`VariantSpec`, or a count: that many variants, each of a kind drawn from ``seed``
            (rich_pile 50 %, walled_pile 20 %, barrier 20 %, no_rich_pile 10 %) with all its parameters drawn
            from a seed derived from ``seed`` and its index.
        seed: Root seed for drawn variants (unused for presets and explicit specs).

    Returns:
        The variants, in order; deterministic in ``(names_or_count, seed)``.

    Raises:
        VariantError: For a negative count, an unknown name, or an invalid spec.
    """
    if isinstance(names_or_count, bool):
        raise VariantError(f"names_or_count must be a count or a list of names/specs, got {names_or_count!r}")
    if isinstance(names_or_count, (int, np.integer)):
        count = int(names_or_count)
        if count < 0:
            raise VariantError(f"the variant count must be >= 0, got {count}")
        return [make_variant(_drawn_spec(seed, index)) for index in range(count)]
    if isinstance(names_or_count, str):
        raise VariantError(f"pass a list of variant names, not a single string ({names_or_count!r})")
    return [make_variant(item) for item in names_or_count]


def shipped_variant_name(preset: str) -> str:
    """The shipped map name of a preset in :data:`SHIPPED_VARIANTS` (``"variant_<preset>"``)."""
    return f"variant_{preset}"


# ------------------------------------------------------------------------------------------------- generation


def _drawn_spec(seed: int, index: int) -> VariantSpec:
    rng = numpy_rng(seed, "variant_family", index)
    kind = str(rng.choice(["rich_pile", "walled_pile", "barrier", "no_rich_pile"], p=[0.5, 0.2, 0.2, 0.1]))
    return VariantSpec(kind=kind, seed=derive_seed(seed, "variant_family", index, "spec") % (2**31))  # type: ignore[arg-type]


def _params(spec: VariantSpec) -> StrictModel:
    model = _PARAM_MODELS[spec.kind]
    try:
        return model.model_validate(spec.parameters)
    except ValidationError as error:
        message = format_validation_error(error, model).replace(model.__name__, f"{spec.kind} parameters", 1)
        raise VariantError(message) from None


def _food_d37(seed: int) -> Variant:
    grid = load_map("food_d37")
    apples = grid.apple_cells
    rich = tuple(cell for cell in apples if cell[0] >= FOOD_D37_RICH_REGION[0][0])
    small = tuple(cell for cell in apples if cell[0] < FOOD_D37_RICH_REGION[0][0])
    return Variant(
        name="food_d37",
        kind="food_d37",
        map_text=grid.to_text(),
        rich_region=FOOD_D37_RICH_REGION,
        parameters={},
        seed=seed,
        rich_apples=rich,
        small_apples=small,
    )


class _Draws:
    """Values drawn from one seed. Every draw is taken whether or not the parameter was given, so giving one
    parameter never shifts the draws of the others."""

    def __init__(self, seed: int, kind: str) -> None:
        self._rng = numpy_rng(seed, "variant", kind)

    def pick(self, options: Sequence[Any], given: Any) -> Any:
        value = options[int(self._rng.integers(len(options)))]
        return value if given is None else given

    def integer(self, low: int, high: int, given: int | None) -> int:
        """Uniform in low..high inclusive (a fraction is drawn so the stream does not depend on the range)."""
        u = float(self._rng.random())
        if given is not None:
            return given
        if high < low:
            raise _NoRoom(f"no room: range {low}..{high} is empty")
        return low + min(int(u * (high - low + 1)), high - low)


class _NoRoom(Exception):
    """A drawn layout does not fit; the generator draws again."""


@dataclass
class _Layout:
    width: int
    height: int
    rich: list[tuple[int, int]] = field(default_factory=list)
    small: list[tuple[int, int]] = field(default_factory=list)
    walls: set[tuple[int, int]] = field(default_factory=set)
    resolved: dict[str, Any] = field(default_factory=dict)


def _generate(spec: VariantSpec) -> Variant:
    params = _params(spec)
    if spec.kind == "barrier" and getattr(params, "place", None) not in (None, *_BARRIER_PLACES):
        raise VariantError(
            f"barrier place {params.place!r} leaves no room for a wall; allowed: {', '.join(_BARRIER_PLACES)}"
        )
    given = params.model_dump(exclude_none=True, exclude_unset=True)
    drawn_any = any(
        getattr(params, name) is None for name in type(params).model_fields if name not in ("width", "height")
    )
    draws = _Draws(spec.seed, spec.kind)
    last_reason = ""
    for _ in range(_MAX_DRAWS if drawn_any else 1):
        try:
            layout = _draw_layout(spec.kind, params, draws)
            text = _render(layout)
            _check_map(text, layout)
        except (_NoRoom, VariantError) as error:
            last_reason = str(error)
            continue
        return _variant_from_layout(spec, layout, text)
    if not drawn_any:
        raise VariantError(f"{spec.kind} parameters {given}: {last_reason}")
    raise VariantError(
        f"{spec.kind} with seed {spec.seed}: no valid layout in {_MAX_DRAWS} draws ({last_reason})"
    )


def _draw_layout(kind: str, params: Any, draws: _Draws) -> _Layout:
    """Draw the parameters left out and lay out the piles and walls (raises _NoRoom for a misfit draw)."""
    width, height = params.width, params.height
    layout = _Layout(width, height, resolved={"width": width, "height": height})
    if kind != "no_rich_pile":
        places = _BARRIER_PLACES if kind == "barrier" else PLACES
        place = draws.pick(places, params.place)
        if kind == "barrier" and place not in _BARRIER_PLACES:
            raise VariantError(
                f"barrier place {place!r} leaves no room for a wall; allowed: {_BARRIER_PLACES}"
            )
        radius = draws.integer(1, 3, params.radius)
        anchor = _anchor(place, width, height)
        lo_x, hi_x = radius, width - 1 - radius
        lo_y, hi_y = radius + 1, height - 1 - radius  # the rich pile stays off row 0
        dx = draws.integer(
            max(-2, lo_x - anchor[0]),
            min(2, hi_x - anchor[0]),
            None if params.offset is None else params.offset[0],
        )
        dy = draws.integer(
            max(-2, lo_y - anchor[1]),
            min(2, hi_y - anchor[1]),
            None if params.offset is None else params.offset[1],
        )
        centre = (anchor[0] + dx, anchor[1] + dy)
        if not (lo_x <= centre[0] <= hi_x and lo_y <= centre[1] <= hi_y):
            raise VariantError(
                f"rich pile centre {centre} (place {place!r} anchor {anchor} + offset {(dx, dy)}) "
                f"must lie in "
                f"x {lo_x}..{hi_x}, y {lo_y}..{hi_y} for radius {radius} on a {width}x{height} map"
            )
        layout.rich = _diamond(centre, radius)
        layout.resolved.update(place=place, radius=radius, offset=(dx, dy))

    length = draws.pick((1, 3, 5), None if params.small_size is None else params.small_size[0])
    rows = draws.pick((1, 1, 2), None if params.small_size is None else params.small_size[1])
    sx = draws.integer(10, 20, None if params.small_pile is None else params.small_pile[0])
    sy = draws.integer(2, min(9, height - 3), None if params.small_pile is None else params.small_pile[1])
    layout.small = [(x, y) for x in range(sx, sx + length) for y in range(sy, sy + rows)]
    layout.resolved.update(small_pile=(sx, sy), small_size=(length, rows))
    _check_small_pile(layout, kind)

    if kind == "walled_pile":
        _draw_enclosure(layout, params, draws)
    elif kind == "barrier":
        _draw_barrier(layout, params, draws)
    return layout


def _anchor(place: str, width: int, height: int) -> tuple[int, int]:
    """The centre of the rich pile at a place before the offset (east on 60x20 is food_d37's (56, 6))."""
    return {
        "east": (width - 4, round(0.3 * height)),
        "north_east": (width - 6, 3),
        "south_east": (width - 6, height - 5),
        "middle": (width // 2, height // 2),
        "near_spawn": (5, height // 2 - 2),
        "south_west": (6, height - 4),
    }[place]


def _diamond(centre: tuple[int, int], radius: int) -> list[tuple[int, int]]:
    cx, cy = centre
    return [
        (x, y)
        for x in range(cx - radius, cx + radius + 1)
        for y in range(cy - radius, cy + radius + 1)
        if abs(x - cx) + abs(y - cy) <= radius
    ]


def _bbox(cells: Sequence[tuple[int, int]]) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) inclusive."""
    xs = [c[0] for c in cells]
    ys = [c[1] for c in cells]
    return min(xs), min(ys), max(xs), max(ys)


def _check_small_pile(layout: _Layout, kind: str) -> None:
    for x, y in layout.small:
        if not (0 <= x < layout.width and 0 <= y < layout.height):
            raise VariantError(f"small pile cell ({x}, {y}) is off the {layout.width}x{layout.height} map")
    if layout.rich:
        margin = _KEEP_OUT[kind]
        x0, y0, x1, y1 = _bbox(layout.rich)
        for x, y in layout.small:
            if x0 - margin <= x <= x1 + margin and y0 - margin <= y <= y1 + margin:
                raise VariantError(
                    f"small pile cell ({x}, {y}) is within {margin} cells of the rich pile "
                    f"(x {x0}..{x1}, y {y0}..{y1})"
                )


def _draw_enclosure(layout: _Layout, params: Any, draws: _Draws) -> None:
    """A wall ring one cell outside the pile's bounding box, with one opening centred on one side."""
    W, H = layout.width, layout.height
    x0, y0, x1, y1 = _bbox(layout.rich)
    ix0, iy0, ix1, iy1 = x0 - 1, y0 - 1, x1 + 1, y1 + 1  # interior: the pile plus one free cell around it
    wx0, wy0, wx1, wy1 = ix0 - 1, iy0 - 1, ix1 + 1, iy1 + 1  # the ring
    # A side whose ring line falls on or beyond the map border is closed by the border itself.
    open_sides = [
        side
        for side, line in (("west", wx0), ("north", wy0), ("south", wy1), ("east", wx1))
        if (0 <= line < W if side in ("west", "east") else 0 <= line < H)
    ]
    opening = draws.pick(open_sides or ["west"], params.opening)
    if opening not in open_sides:
        raise VariantError(
            f"opening {opening!r} lies on the map border; "
            f"the enclosure's open sides are {open_sides or 'none'}"
        )
    side_length = (iy1 - iy0 + 1) if opening in ("west", "east") else (ix1 - ix0 + 1)
    opening_width = draws.integer(1, 3, params.opening_width)
    if opening_width > side_length:
        raise VariantError(f"opening_width {opening_width} exceeds the enclosure side ({side_length} cells)")
    ring = {
        (x, y)
        for x in range(wx0, wx1 + 1)
        for y in range(wy0, wy1 + 1)
        if (x in (wx0, wx1) or y in (wy0, wy1)) and 0 <= x < W and 0 <= y < H
    }
    if opening in ("west", "east"):
        line = wx0 if opening == "west" else wx1
        first = iy0 + (side_length - opening_width) // 2
        gap = {(line, y) for y in range(first, first + opening_width)}
    else:
        line = wy0 if opening == "north" else wy1
        first = ix0 + (side_length - opening_width) // 2
        gap = {(x, line) for x in range(first, first + opening_width)}
    layout.walls = ring - gap
    layout.resolved.update(opening=opening, opening_width=opening_width)


def _draw_barrier(layout: _Layout, params: Any, draws: _Draws) -> None:
    """A wall column between the small and the rich pile, spanning the map except one gap."""
    H = layout.height
    small_east = max(x for x, _ in layout.small)
    rich_west = min(x for x, _ in layout.rich)
    low = max(SPAWN_ROW_CELLS, small_east + 2)
    high = rich_west - 2
    wall_x = draws.integer(low, high, params.wall_x)
    if not low <= wall_x <= high:
        raise VariantError(
            f"wall_x {wall_x} must lie between the small pile and the rich pile: {low}..{high}"
        )
    gap_height = draws.integer(1, 3, params.gap_height)
    gap_y = draws.integer(0, H - gap_height, params.gap_y)
    if gap_y + gap_height > H:
        raise VariantError(f"the gap rows {gap_y}..{gap_y + gap_height - 1} must lie in 0..{H - 1}")
    layout.walls = {(wall_x, y) for y in range(H) if not gap_y <= y < gap_y + gap_height}
    layout.resolved.update(wall_x=wall_x, gap_y=gap_y, gap_height=gap_height)


def _render(layout: _Layout) -> str:
    grid = [[EMPTY] * layout.width for _ in range(layout.height)]
    for x, y in layout.walls:
        grid[y][x] = WALL
    for x, y in [*layout.rich, *layout.small]:
        if grid[y][x] == WALL:
            raise VariantError(f"apple cell ({x}, {y}) falls on a wall")
        grid[y][x] = APPLE
    return "\n".join("".join(row) for row in grid) + "\n"


def _check_map(text: str, layout: _Layout) -> None:
    """Raise VariantError unless the map keeps the spawn row free, reaches every apple and loads as a game."""
    grid = load_map(text)
    blocked = [x for x in range(min(SPAWN_ROW_CELLS, grid.width)) if grid.walls[x, 0] or grid.apples[x, 0]]
    if blocked:
        raise VariantError(
            f"row 0 must stay free of walls and apples at x 0..{SPAWN_ROW_CELLS - 1}; blocked at x {blocked}"
        )
    connected = reachable(grid.walls, (0, 0))
    stranded = [cell for cell in grid.apple_cells if not connected[cell]]
    if stranded:
        raise VariantError(f"apples {stranded[:4]} cannot be reached from the spawn")
    try:
        CrossingConfig(map=text)
    except ValidationError as error:
        raise VariantError(format_validation_error(error, CrossingConfig)) from None


def _variant_from_layout(spec: VariantSpec, layout: _Layout, text: str) -> Variant:
    rich_region: Zone | None = None
    if layout.rich:
        x0, y0, x1, y1 = _bbox(layout.rich)
        rich_region = ((x0, y0), (x1 - x0 + 1, y1 - y0 + 1))
    digest = hashlib.sha256(text.encode()).hexdigest()[:6]
    place = layout.resolved.get("place")
    name = f"{spec.kind}-{place}-{digest}" if place else f"{spec.kind}-{digest}"
    return Variant(
        name=name,
        kind=spec.kind,
        map_text=text,
        rich_region=rich_region,
        parameters=dict(layout.resolved),
        seed=spec.seed,
        rich_apples=tuple(sorted(layout.rich)),
        small_apples=tuple(sorted(layout.small)),
    )


__all__ = [
    "DRAWN_PARAMETERS",
    "FOOD_D37_RICH_REGION",
    "KINDS",
    "NAMED_VARIANTS",
    "PLACES",
    "SHIPPED_VARIANTS",
    "SIDES",
    "Place",
    "Variant",
    "VariantError",
    "VariantKind",
    "VariantSpec",
    "make_variant",
    "shipped_variant_name",
    "variant_family",
]
