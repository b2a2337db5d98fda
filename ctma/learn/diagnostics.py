"""Learning-dynamics diagnostics of a REINFORCE update: what each layer's gradient, Adam state and parameters
did in one episode, per training run.

A training curve says *that* two implementations learn differently; these say *where*. After an episode's
update, :func:`update_diagnostics` reads, for every run of a :class:`~ctma.learn.trainer.MultiRunTrainer` (or any
stacked policy with a :class:`~ctma.learn.reinforce.StackedAdam`):

* the gradient norm of each parameter tensor before clipping (the update leaves the clipped gradient in
  ``.grad``; it is scaled back by the clip coefficient) and whether the clip acted;
* the mean of Adam's second moment ``exp_avg_sq`` of each parameter tensor;
* the mean absolute value of each normalisation shift (``norm*.bias``) and convolution bias (``conv*.bias``),
  the parameters that constant channels (all-zero observations) make noisy in plain float arithmetic;

and from the episode's :class:`~ctma.learn.rollout.Rollout`: the fraction of agent-steps with an all-zero
observation (tagged agents), the fraction of the others that fired the laser, crossed and apples.

Every figure is a mean over the run's networks (agents), so one row describes one run in one episode. The
functions only read: they change no parameter, gradient or optimiser state.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ctma.learn.reinforce import StackedAdam

#: Parameters whose mean absolute value is reported (the ones constant channels make noisy).
WATCHED_PARAMETERS = ("conv1.bias", "conv2.bias", "conv3.bias", "norm1.bias", "norm2.bias", "norm3.bias")


def clip_coefficients(grad_norms: Tensor, max_grad_norm: float | Sequence[float] | np.ndarray | None) -> Tensor:
    """The factor each network's gradient was scaled by when clipped (1 where the clip did not act).

    Args:
        grad_norms: (K,) gradient norms before clipping.
        max_grad_norm: The clip (one, one per network, or None).
    """
    norms = torch.as_tensor(grad_norms, dtype=torch.float64)
    if max_grad_norm is None:
        return torch.ones_like(norms)
    limit = torch.as_tensor(np.broadcast_to(np.asarray(max_grad_norm, dtype=np.float64), norms.shape).copy())
    return torch.clamp(limit / (norms + 1e-6), max=1.0)


@torch.no_grad()
def parameter_diagnostics(
    named_parameters: Iterable[tuple[str, Tensor]],
    optimizer: StackedAdam,
    grad_norms: Tensor,
    max_grad_norm: float | Sequence[float] | np.ndarray | None,
    networks: Sequence[range],
) -> list[dict[str, float]]:
    """Per-group figures of stacked parameters after one update (one dict per group of networks).

    Args:
        named_parameters: (name, stacked parameter (K, ...)) pairs, in the optimiser's order.
        optimizer: The Adam whose ``exp_avg_sq`` follows ``named_parameters``' order.
        grad_norms: (K,) gradient norms before clipping (what the update returned).
        max_grad_norm: The clip the update applied.
        networks: One range of network indices per group (e.g. per training run).

    Returns:
        Per group: ``grad_norm`` (mean over networks), ``clipped`` (fraction of networks the clip acted on),
        ``grad_norm.<name>``, ``adam_v.<name>`` (mean second moment) and, for :data:`WATCHED_PARAMETERS`,
        ``abs.<name>``.
    """
    coefficients = clip_coefficients(grad_norms, max_grad_norm)
    norms = torch.as_tensor(grad_norms, dtype=torch.float64)
    rows: list[dict[str, float]] = [
        {
            "grad_norm": float(norms[list(r)].mean()),
            "clipped": float((coefficients[list(r)] < 1.0).double().mean()),
        }
        for r in networks
    ]
    for (name, param), second in zip(named_parameters, optimizer.exp_avg_sq, strict=True):
        k = param.shape[0]
        grad = param.grad if param.grad is not None else torch.zeros_like(param)
        layer_norm = grad.reshape(k, -1).double().norm(dim=1) / coefficients
        moment = second.reshape(k, -1).double().mean(dim=1)
        magnitude = param.reshape(k, -1).double().abs().mean(dim=1)
        for row, r in zip(rows, networks, strict=True):
            index = list(r)
            row[f"grad_norm.{name}"] = float(layer_norm[index].mean())
            row[f"adam_v.{name}"] = float(moment[index].mean())
            if name in WATCHED_PARAMETERS:
                row[f"abs.{name}"] = float(magnitude[index].mean())
    return rows


def rollout_diagnostics(observations: np.ndarray, actions: np.ndarray, laser_action: int) -> dict[str, float]:
    """Tagged and laser fractions of one run's episode.

    Args:
        observations: Packed uint8 (T, E, N, W, D) observations the actions were chosen from.
        actions: (T, E, N) sampled actions.
        laser_action: The game's laser action id.

    Returns:
        ``tagged_fraction`` (agent-steps whose observation is all zero) and ``laser_fraction`` (of the other
        agent-steps, those whose sampled action is the laser).
    """
    seen = observations.reshape(*observations.shape[:3], -1).any(axis=-1)
    acting = int(seen.sum())
    fired = int(((actions == laser_action) & seen).sum())
    return {
        "tagged_fraction": float(1.0 - seen.mean()) if seen.size else 0.0,
        "laser_fraction": fired / acting if acting else 0.0,
    }


def update_diagnostics(
    trainer: Any, metrics: Sequence[Mapping[str, Any]], laser_action: int
) -> list[dict[str, float]]:
    """One row per run of a :class:`~ctma.learn.trainer.MultiRunTrainer` after its last ``train_episode``.

    Args:
        trainer: The trainer (its ``policy``, ``optimizer``, ``last_rollout`` and clip are read).
        metrics: What that ``train_episode`` returned (its ``grad_norm`` per network, crossed, apples).
        laser_action: The game's laser action id.

    Returns:
        Per run: ``episode``, ``crossed``, ``apples_per_agent``, the rollout's fractions
        (:func:`rollout_diagnostics`) and the parameters' figures (:func:`parameter_diagnostics`).
    """
    networks = [trainer.run_networks(r) for r in range(trainer.num_runs)]
    grad_norms = torch.tensor([g for m in metrics for g in m["grad_norm"]], dtype=torch.float64)
    rows = parameter_diagnostics(
        trainer.policy.stacked_parameters(),
        trainer.optimizer,
        grad_norms,
        trainer._max_grad_norms(),
        networks,
    )
    rollout = trainer.last_rollout
    b = trainer.envs_per_run
    for r, (row, m) in enumerate(zip(rows, metrics, strict=True)):
        envs = slice(r * b, (r + 1) * b)
        row.update(rollout_diagnostics(rollout.observations[:, envs], rollout.actions[:, envs], laser_action))
        row["episode"] = float(m["episode"])
        row["crossed"] = float(m["crossed"])
        row["apples_per_agent"] = float(m["apples_per_agent"])
    return rows


__all__ = [
    "WATCHED_PARAMETERS",
    "clip_coefficients",
    "parameter_diagnostics",
    "rollout_diagnostics",
    "update_diagnostics",
]
