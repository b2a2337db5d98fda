"""Crossing game variants: valid maps, exact metadata, determinism from the seed, and clear errors."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from ctma.config import ConfigError
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.variants import (
    FOOD_D37_RICH_REGION,
    KINDS,
    NAMED_VARIANTS,
    SHIPPED_VARIANTS,
    Variant,
    VariantError,
    VariantSpec,
    make_variant,
    shipped_variant_name,
    variant_family,
)
from ctma.roles.world import favourability, goal
from ctma.sims.grid import load_map

FOOD_D37_PARAMETERS = {
    "place": "east",
    "radius": 2,
    "offset": (0, 0),
    "small_pile": (14, 5),
    "small_size": (3, 1),
}


def reachable_from_spawn(walls: np.ndarray) -> np.ndarray:
    """Independent flood fill over non-wall cells from map (0, 0)."""
    width, height = walls.shape
    seen = np.zeros_like(walls)
    seen[0, 0] = True
    queue = deque([(0, 0)])
    while queue:
        x, y = queue.popleft()
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < width and 0 <= ny < height and not walls[nx, ny] and not seen[nx, ny]:
                seen[nx, ny] = True
                queue.append((nx, ny))
    return seen


def assert_valid_variant(variant: Variant) -> None:
    grid = load_map(variant.map_text)
    assert (grid.width, grid.height) == variant.size
    # The default 10 agents spawn at (i, 0): that row segment holds no wall and no apple.
    assert not grid.walls[:10, 0].any() and not grid.apples[:10, 0].any()
    reach = reachable_from_spawn(grid.walls)
    assert all(reach[cell] for cell in grid.apple_cells)
    assert sorted(grid.apple_cells) == sorted(variant.rich_apples + variant.small_apples)
    if variant.rich_region is None:
        assert variant.rich_apples == ()
    else:
        (x0, y0), (w, h) = variant.rich_region
        inside = lambda c: x0 <= c[0] < x0 + w and y0 <= c[1] < y0 + h  # noqa: E731
        assert variant.rich_apples and all(inside(c) for c in variant.rich_apples)
        assert not any(inside(c) for c in variant.small_apples)
    config = variant.config(episode_length=5)
    env = CrossingVecEnv(2, config=config)
    for _ in range(3):
        env.step(np.full((2, config.num_agents), 7))


@pytest.mark.parametrize("name", list(NAMED_VARIANTS))
def test_named_variants_are_valid(name: str) -> None:
    variant = make_variant(name)
    assert variant.name == name
    assert variant.size == (60, 20)
    assert_valid_variant(variant)


def test_food_d37_is_the_original_with_the_papers_crossed_region() -> None:
    variant = make_variant("food_d37")
    assert variant.map_text == load_map("food_d37").to_text()
    assert variant.rich_region == FOOD_D37_RICH_REGION == ((31, 0), (29, 20))
    assert variant.small_apples == ((14, 5), (15, 5), (16, 5))
    assert len(variant.rich_apples) == 13
    assert make_variant(VariantSpec()) == variant  # the default spec is food_d37


def test_rich_pile_with_food_d37_parameters_reproduces_the_map() -> None:
    variant = make_variant(VariantSpec(kind="rich_pile", parameters=FOOD_D37_PARAMETERS, seed=123))
    assert variant.map_text == load_map("food_d37").to_text()
    assert variant.rich_region == ((54, 4), (5, 5))  # the diamond's bounding box


def test_presets_hold_the_facts_they_advertise() -> None:
    assert make_variant("near_spawn").rich_region == ((3, 6), (5, 5))
    assert make_variant("no_rich").rich_region is None
    big = make_variant("big_small_pile")
    assert len(big.small_apples) == 10 and len(big.rich_apples) == 5
    walled = load_map(make_variant("walled_east").map_text)
    # The enclosure's west side (x = 52, y 2..10) is open at y = 6 only.
    assert [y for y in range(2, 11) if not walled.walls[52, y]] == [6]
    barrier = load_map(make_variant("barrier_east").map_text)
    assert [y for y in range(20) if not barrier.walls[30, y]] == [16, 17]


def test_the_family_has_no_single_right_goal() -> None:
    goals = {
        name: goal(favourability(load_map(make_variant(name).map_text).apples)) for name in NAMED_VARIANTS
    }
    assert goals["food_d37"] == (54, 4)
    assert goals["near_spawn"] == (3, 6)
    assert goals["big_small_pile"] == (13, 2)  # the enlarged small pile beats the sparse rich one
    assert len(set(goals.values())) >= 6


@pytest.mark.parametrize("name", SHIPPED_VARIANTS)
def test_shipped_variant_maps_match_the_generator(name: str) -> None:
    assert load_map(shipped_variant_name(name)).to_text() == make_variant(name).map_text


def test_drawn_family_is_valid_and_deterministic() -> None:
    family = variant_family(30, seed=7)
    assert len(family) == 30
    for variant in family:
        assert_valid_variant(variant)
    again = variant_family(30, seed=7)
    assert [v.map_text for v in family] == [v.map_text for v in again]
    assert [v.name for v in family] == [v.name for v in again]
    other = variant_family(30, seed=8)
    assert [v.map_text for v in family] != [v.map_text for v in other]
    assert {v.kind for v in family} == set(KINDS) - {"food_d37"}
    assert len({v.parameters.get("place") for v in family if v.kind != "no_rich_pile"}) >= 4


def test_resolved_parameters_remake_the_variant_from_any_seed() -> None:
    for variant in variant_family(8, seed=1):
        remade = make_variant(VariantSpec(kind=variant.kind, parameters=variant.parameters, seed=999))
        assert remade.map_text == variant.map_text
        assert remade.rich_region == variant.rich_region
        assert make_variant(variant.spec) == variant


def test_giving_one_parameter_keeps_the_other_draws() -> None:
    drawn = make_variant(VariantSpec(kind="rich_pile", seed=11))
    pinned = make_variant(
        VariantSpec(kind="rich_pile", parameters={"radius": drawn.parameters["radius"]}, seed=11)
    )
    assert pinned.map_text == drawn.map_text


def test_same_spec_same_variant_and_seed_changes_it() -> None:
    a = make_variant(VariantSpec(kind="walled_pile", seed=4))
    b = make_variant({"kind": "walled_pile", "seed": 4})
    assert a == b
    maps = {make_variant(VariantSpec(kind="walled_pile", seed=s)).map_text for s in range(6)}
    assert len(maps) > 1


def test_family_from_names_and_specs() -> None:
    family = variant_family(["food_d37", VariantSpec(kind="barrier", seed=2), "walled_east"])
    assert [v.kind for v in family] == ["food_d37", "barrier", "walled_pile"]
    assert family[2].name == "walled_east"
    assert variant_family(0) == []


def test_map_size_parameters() -> None:
    variant = make_variant(VariantSpec(kind="rich_pile", parameters={"width": 40, "height": 14}, seed=3))
    assert variant.size == (40, 14)
    assert_valid_variant(variant)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"kind": "lake"}, "kind"),
        ({"kind": "rich_pile", "parameters": {"colour": "red"}}, "colour"),
        ({"kind": "rich_pile", "parameters": {"radius": 5}}, "radius"),
        ({"kind": "rich_pile", "parameters": {"place": "moon"}}, "place"),
        ({"kind": "food_d37", "parameters": {"radius": 1}}, "radius"),
        ({"kind": "rich_pile", "seed": -1}, "seed"),
        (
            {"kind": "rich_pile", "parameters": {**FOOD_D37_PARAMETERS, "small_pile": (52, 5)}},
            "within 2 cells of the rich pile",
        ),
        ({"kind": "barrier", "parameters": {"place": "near_spawn"}}, "no room for a wall"),
        (
            {
                "kind": "walled_pile",
                "parameters": {**FOOD_D37_PARAMETERS, "opening": "east", "opening_width": 1},
            },
            "lies on the map border",
        ),
        (
            {
                "kind": "barrier",
                "parameters": {**FOOD_D37_PARAMETERS, "wall_x": 5, "gap_y": 0, "gap_height": 1},
            },
            "wall_x 5 must lie between",
        ),
        ({"kind": "rich_pile", "parameters": {**FOOD_D37_PARAMETERS, "offset": (9, 0)}}, "must lie in"),
    ],
)
def test_bad_specs_raise_clear_errors(spec: dict, message: str) -> None:
    with pytest.raises(VariantError, match=message):
        make_variant(spec)


def test_bad_family_requests() -> None:
    with pytest.raises(VariantError, match="unknown variant 'atlantis'"):
        variant_family(["atlantis"])
    with pytest.raises(VariantError, match=">= 0"):
        variant_family(-1)
    with pytest.raises(VariantError, match="list of variant names"):
        variant_family("food_d37")  # type: ignore[arg-type]
    assert issubclass(VariantError, ConfigError)


def test_variant_config_is_a_crossing_config() -> None:
    config = make_variant("middle").config(rules="clean")
    assert isinstance(config, CrossingConfig)
    assert config.rules == "clean"
    assert config.grid.apples.sum() == 16
