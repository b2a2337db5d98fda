"""Simulations: the actual games and the simplified training sims built from them.

The sim protocol's names (:mod:`ctma.sims.protocol`) are exported here: what a game implements and declares
(:class:`VecSim`, :class:`GameConfig`, its shapes and its :class:`SuccessMetric`) and how the layers above read
it (:func:`make_vec_sim`, :func:`game_shapes`, :func:`success_metric`).
"""

from ctma.sims.protocol import (
    FOOD_EATEN,
    Actor,
    Cell,
    GameConfig,
    GameShapes,
    SimEvents,
    SimStep,
    SuccessMetric,
    VecSim,
    Zone,
    ate_inside,
    game_shapes,
    make_vec_sim,
    register_game_config,
    success_metric,
)

__all__ = [
    "FOOD_EATEN",
    "Actor",
    "Cell",
    "GameConfig",
    "GameShapes",
    "SimEvents",
    "SimStep",
    "SuccessMetric",
    "VecSim",
    "Zone",
    "ate_inside",
    "game_shapes",
    "make_vec_sim",
    "register_game_config",
    "success_metric",
]
