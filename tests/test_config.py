"""ctma.config: coerce() for config arguments and load_config(), the one way a YAML config is read."""

from __future__ import annotations

from pathlib import Path

import pytest

from ctma.config import ConfigError, coerce, load_config
from ctma.cultures import CultureConfig
from ctma.eval.protocol import EvalProtocolConfig
from ctma.games.crossing.config import CrossingConfig
from ctma.training.config import TrainConfig

SMALL_MAP = "....OO\n......\n......\n"


def test_coerce_takes_an_instance_a_mapping_or_none() -> None:
    config = CultureConfig(id="warlike")
    assert coerce(CultureConfig, config) is config
    assert coerce(CultureConfig, {"id": "warlike"}) == config
    assert coerce(CultureConfig, None) == CultureConfig()
    # Overrides (and copy=True) give a new, validated instance; the given one is left alone.
    changed = coerce(CultureConfig, config, params={"them_hit_reward": 2.0})
    assert changed.params == {"them_hit_reward": 2.0} and config.params == {}
    copied = coerce(CultureConfig, config, copy=True)
    assert copied == config and copied is not config


def test_coerce_names_what_is_wrong() -> None:
    with pytest.raises(ConfigError, match=r"protocol must be a EvalProtocolConfig or a mapping of its fields, got 3"):
        coerce(EvalProtocolConfig, 3, what="protocol")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"must be a CultureConfig, an id string or a mapping of its fields"):
        coerce(CultureConfig, [1], what="culture", also=("an id string",))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="culture takes a CultureConfig, got EvalProtocolConfig"):
        coerce(CultureConfig, EvalProtocolConfig(), what="culture")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"nme: unknown field; allowed fields: id, params"):
        coerce(CultureConfig, {"nme": "x"})


def test_load_config_from_a_file_a_mapping_and_overrides(tmp_path: Path) -> None:
    path = tmp_path / "train.yaml"
    path.write_text("name: small\nculture: {id: pacifist}\n")
    config = load_config(TrainConfig, path, ["culture.params.laser_penalty=-2", "seed=3"])
    assert (config.name, config.culture.params, config.seed) == ("small", {"laser_penalty": -2.0}, 3)
    data = {"name": "small", "culture": {"id": "pacifist"}}
    assert load_config(TrainConfig, data, ["seed=3"]).seed == 3
    assert data == {"name": "small", "culture": {"id": "pacifist"}}, "a mapping source is not changed"
    with pytest.raises(ConfigError, match="must look like key=value"):
        load_config(TrainConfig, data, ["seed"])
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(TrainConfig, tmp_path / "missing.yaml")


def test_a_config_files_map_path_is_read_beside_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "configs"
    (folder / "maps").mkdir(parents=True)
    (folder / "maps" / "small.txt").write_text(SMALL_MAP)
    (folder / "train.yaml").write_text("name: small\nenv: {map: maps/small.txt, num_agents: 2}\n")
    monkeypatch.chdir(tmp_path)  # not the config's folder: the path is the file's, not the working directory's
    config = load_config(TrainConfig, folder / "train.yaml")
    assert config.env.map == SMALL_MAP, "the map's text is kept, so the stored config holds the whole game"
    assert (config.env.grid.width, config.env.grid.height) == (6, 3)
    # A --set value names a file beside the config, or else one in the working directory.
    (tmp_path / "other.txt").write_text(SMALL_MAP.replace("OO", ".O"))
    other = load_config(TrainConfig, folder / "train.yaml", ["env.map=other.txt"])
    assert other.env.map == SMALL_MAP.replace("OO", ".O")
    # Shipped map names and map text pass as they are; outside a file, a path stays a path.
    assert load_config(TrainConfig, folder / "train.yaml", ["env.map=food_d37", "env.num_agents=10"]).env.map == (
        "food_d37"
    )
    assert CrossingConfig(map=str(folder / "maps" / "small.txt"), num_agents=2).map.endswith("small.txt")
    with pytest.raises(ConfigError, match="neither a shipped map"):
        load_config(TrainConfig, folder / "train.yaml", ["env.map=nowhere.txt"])
