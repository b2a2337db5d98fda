"""A shipped team's evaluation region is checked against its map only where the team names one: a team of
another game that names none counts that game's own metric, so the default game's region (the Crossing's, on a
60-wide map) must not refuse it on a small map."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from pydantic import ValidationError

from ctma.teams.spec import TeamSpec

ROOT = Path(__file__).resolve().parents[1]
SMALL_MAP = "#######\n#..G..#\n#.....#\n#######"


def _team_on_small_map(gathering: ModuleType, region: Any) -> dict[str, Any]:
    data = json.loads((ROOT / "ctma/games/crossing/pretrained/baseline/team.json").read_text())
    data.pop("sha256", None)
    data["game"] = {
        "sim": gathering.SIM_ID,
        "map": SMALL_MAP,
        "num_agents": 10,
        "spawn_points": [(1 + i % 5, 1 + i // 5) for i in range(10)],
    }
    protocol = dict(data["evaluation"]["protocol"])
    protocol.pop("crossed_region", None)
    if region is not None:
        protocol["crossed_region"] = region
    data["evaluation"]["protocol"] = protocol
    return data


def test_a_team_naming_no_region_validates_on_a_small_map(gathering: ModuleType) -> None:
    team = TeamSpec.model_validate(_team_on_small_map(gathering, None))
    assert team.game.grid.width == 7


def test_a_region_the_team_names_off_its_map_is_refused(gathering: ModuleType) -> None:
    with pytest.raises(ValidationError, match="crossed_region"):
        TeamSpec.model_validate(_team_on_small_map(gathering, [[31, 0], [29, 20]]))


def test_a_region_the_team_names_on_its_map_is_kept(gathering: ModuleType) -> None:
    team = TeamSpec.model_validate(_team_on_small_map(gathering, [[1, 1], [2, 2]]))
    assert tuple(map(tuple, team.evaluation.protocol.crossed_region)) == ((1, 1), (2, 2))
