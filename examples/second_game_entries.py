"""A plugin's own preset, shipped team and demo for the second game (docs/extending.md, "Presets, teams and demos
of a plugin's own"): load it after the game's plugin,

    ctma --plugin examples/second_game.py --plugin examples/second_game_entries.py presets

The team folder and the demo file it names are looked up only when a command asks for them.
"""

from pathlib import Path

from ctma import registry

HERE = Path(__file__).parent
GAME = {"sim": "gathering-vec-v0", "map": (HERE / "maps" / "gathering.txt").read_text()}
registry.register_preset("gems_quick", lambda: {"name": "gems_quick", "episodes": 200, "steps": 100, "env": GAME},
                         description="200 episodes of 100 steps")                # ctma train preset:gems_quick
registry.register_team("gem_team", lambda: HERE / "teams" / "gem_team")          # ctma evaluate pretrained:gem_team
registry.register_demo("gems", lambda: HERE / "demo.yaml", game="gathering-vec-v0",
                       showcase=("gem_team",))                                   # ctma demo gems
