"""Extending a finished (or unfinished) training run to a larger episode budget.

A run of ``E`` episodes trained on to ``N > E`` episodes is the same run as one trained for ``N`` episodes from
the start exactly when nothing it did in its first ``E`` episodes depended on the budget. In ctma the budget
reaches the update only through the temperature schedule, max(1, t0 - (t0 - 1) * ep / episodes): a run that
samples at t0 = 1 (the paper's temperature baseline) is extendable, an annealed run (t0 > 1) is not, its
temperatures would have been higher. Everything else (seeds, game, culture, zones, learning rates) must be
equal. Such an extension passes through the same parameters, optimizer moments and sampling streams at
episode ``E`` as a fresh run of ``N`` episodes, so it ends bit-identical to it (``tests/experiments/test_extend.py``).

The extended run keeps its directory, metrics and checkpoints. Its marker records the new config's
fingerprint and, under ``extended_from``, each earlier one with its episode count: the checkpoints saved before
the extension carry the earlier fingerprint and stay valid. The marker is written before the config; a run
killed between the two writes is completed the next time it is resumed (the new config is a function of the
old one and the budget, :func:`extended_config`).
"""

from __future__ import annotations

import json
from typing import Any

from ctma.config import dump_yaml, load_config, load_yaml
from ctma.io.checkpoint import config_fingerprint
from ctma.io.files import atomic_write_text
from ctma.io.runs import RunDir
from ctma.learn.schedules import temperature
from ctma.training.config import TrainConfig

EXTENDED_FROM = "extended_from"


def extended_config(own: TrainConfig, episodes: int) -> TrainConfig:
    """``own`` with a budget of ``episodes``: the temperature schedule's length follows the budget when it
    followed it in ``own`` (``learn.episodes == episodes``), and nothing else changes."""
    data: dict[str, Any] = own.model_dump(mode="json")
    data["episodes"] = episodes
    if own.learn.episodes == own.episodes:
        data["learn"]["episodes"] = episodes
    return load_config(TrainConfig, data)


def extension_blocker(own: TrainConfig, new: TrainConfig, done: int) -> str | None:
    """Why training ``own`` (``done`` episodes trained) on under ``new`` would not equal a fresh run of ``new``
    (``None``: it would).

    Args:
        own: The run's config.
        new: The config asked for, with a larger budget.
        done: Episodes the run has trained (its latest checkpoint).
    """
    if config_fingerprint(extended_config(own, new.episodes)) != config_fingerprint(new):
        return "the configs differ in more than `episodes` (only the budget may grow)"
    if new.episodes <= own.episodes:
        return f"the budget {new.episodes} is not larger than the run's {own.episodes} episodes"
    for label, before, after in zip(own.run_labels(), own.run_learn_configs(), new.run_learn_configs(), strict=True):
        if any(
            temperature(ep, before.t0, before.episodes) != temperature(ep, after.t0, after.episodes)
            for ep in range(done)
        ):
            return (
                f"run {label!r} anneals its temperature over the budget (t0 = {before.t0}): its first {done} "
                "episodes would have sampled at other temperatures (only runs at t0 = 1 extend)"
            )
    return None


def checkpoint_fingerprints(run: RunDir) -> set[str]:
    """The config fingerprints a checkpoint of ``run`` may carry: the run's and those it was extended from."""
    info = run.info
    return {str(info["fingerprint"])} | {str(e["fingerprint"]) for e in info.get(EXTENDED_FROM, [])}


def extend_run(run: RunDir, own: TrainConfig, new: TrainConfig) -> None:
    """Make ``run`` (of config ``own``) a run of ``new``: the marker first (with ``own``'s fingerprint under
    ``extended_from``), then the config. The caller holds the run's lock and has checked
    :func:`extension_blocker`."""
    info = dict(run.info)
    history = list(info.get(EXTENDED_FROM, []))
    history.append({"fingerprint": info["fingerprint"], "episodes": own.episodes, "extended_to": new.episodes})
    info.update({"fingerprint": config_fingerprint(new), EXTENDED_FROM: history})
    atomic_write_text(run.path / run.marker_name, _json(info))
    atomic_write_text(run.path / "config.yaml", dump_yaml(new))


def finish_interrupted_extension(run: RunDir) -> None:
    """If ``run`` was killed between the two writes of :func:`extend_run` (the marker records an extension
    its config does not have yet), write its extended config; the caller holds the lock."""
    history = run.info.get(EXTENDED_FROM, [])
    if not history:
        return
    last = history[-1]
    config = load_config(TrainConfig, load_yaml(run.path / "config.yaml"))
    # Compared by budget, not by fingerprint: a marker's fingerprint is the one computed when it was written,
    # and later ctma versions may add config fields with defaults.
    if config.episodes == int(last["episodes"]) != int(last["extended_to"]):
        atomic_write_text(run.path / "config.yaml", dump_yaml(extended_config(config, int(last["extended_to"]))))


def _json(info: dict[str, Any]) -> str:
    return json.dumps(info, indent=2) + "\n"


__all__ = [
    "EXTENDED_FROM",
    "checkpoint_fingerprints",
    "extend_run",
    "extended_config",
    "extension_blocker",
    "finish_interrupted_extension",
]
