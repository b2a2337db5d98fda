"""REINFORCE as the original trained the Crossing agents, for many independent networks at once.

The original's training is described in docs/crossing.md, "How the original trained".

Per agent and episode:

1. per-step reward r_t = env reward + culture reward;
2. returns G_t = r_t + gamma * G_{t+1} over **every** step (tagged steps included), gamma = 0.99;
3. z-scored per agent per episode: G_hat = (G - mean(G)) / (std(G) + 1.1e-7), std unbiased (N - 1);
4. loss = **sum** over t of -log pi_T(a_t | s_t) * G_hat_t, with the temperature-scaled softmax pi_T;
5. backward, gradient-norm clip per network (max norm 8000 in the paper), one Adam step (lr 1e-3).

No entropy bonus, no baseline or critic, no minibatching. Networks are stacked (see
:class:`~ctma.learn.networks.BatchedTeamPolicy`); the loss of all networks is summed into one backward pass,
which is exact because no parameter is shared between networks. Adam is elementwise, so one Adam over stacked
parameters equals one Adam per network (:class:`StackedAdam` also allows one learning rate per network), but
the gradient norm for clipping is computed per network (:func:`clip_grad_norms_`).

With B > 1 episodes per update (B envs per run), each episode is z-scored on its own and the loss is the sum
over steps of the **mean** over the B episodes (``episode_aggregation="mean"``, the default: the gradient
keeps the scale of the paper's one-episode update) or of their sum (``"sum"``). B = 1 is the paper's update
either way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from pydantic import Field, field_validator, model_validator
from torch import Tensor

from ctma.config import StrictModel
from ctma.learn.networks import NORM_KINDS, BatchedTeamPolicy


class ReinforceConfig(StrictModel):
    """Hyperparameters of one training run; the defaults are the paper's.

    See docs/crossing.md, "How the original trained".

    ``t0`` and ``episodes`` define the temperature schedule max(1, t0 - (t0 - 1) * ep / episodes).
    """

    gamma: float = Field(0.99, description="discount factor, in [0, 1]")
    lr: float = Field(1e-3, description="Adam learning rate, in (0, 1]")
    adam_betas: tuple[float, float] = Field((0.9, 0.999), description="Adam betas, each in [0, 1)")
    adam_eps: float = Field(1e-8, description="Adam epsilon, in (0, 1]")
    max_grad_norm: float | None = Field(
        8000.0,
        description="per-network gradient-norm clip, > 0 (the paper: 8000, effectively never active); "
        "None disables clipping",
    )
    return_eps: float = Field(1.1e-7, description="added to the return std when z-scoring, in [0, 1]")
    normalize_returns: bool = Field(True, description="z-score the returns per agent per episode")
    t0: float = Field(1.0, description="initial softmax temperature, in [1, 1000]")
    episodes: int = Field(3000, description="episodes over which the temperature anneals towards 1, >= 1")
    norm: Literal["instance", "none"] = Field("instance", description="normalisation after each conv")
    stable_norm: bool = Field(
        True,
        description="normalise constant channels (all-zero observations of tagged agents) to exactly 0 "
        "instead of rounding noise (see ctma.learn.networks)",
    )
    share_parameters: bool = Field(False, description="one network for all agents of a run")
    network_groups: Literal["team"] | list[int] | None = Field(
        None,
        description="which network each agent of a run trains, its members' gradients summed: 'team' (one "
        "network per team of the game), a list of one group index per agent (0..K-1, each used: e.g. one "
        "network per role), or None (one per agent; one for all with share_parameters)",
    )
    dedup_tagged: bool = Field(
        True,
        description="evaluate the all-zero observation (every tagged step) once per agent in the update and "
        "weight its log-probabilities by the summed returns per action: the same gradient (to float "
        "rounding), less work",
    )
    dedup_observations: bool = Field(
        False,
        description="with dedup_tagged: evaluate every repeated observation of an agent once in the update (not "
        "only the all-zero one), weighting its log-probabilities by the summed returns per action: the same "
        "gradient in exact arithmetic, less work, other float rounding than the default (off: the committed "
        "results' bits)",
    )
    skip_tagged_forward: bool = Field(
        True,
        description="in the rollout, evaluate each network on the all-zero observation once per episode and "
        "send only the agents that see something through the networks: the same probabilities (to float "
        "rounding), less work",
    )
    episode_aggregation: Literal["mean", "sum"] = Field(
        "mean", description="how the loss combines the B episodes of one update (B envs per run)"
    )

    @model_validator(mode="after")
    def _dedup_observations_needs_dedup_tagged(self) -> ReinforceConfig:
        if self.dedup_observations and not self.dedup_tagged:
            raise ValueError("dedup_observations needs dedup_tagged (it extends its packed update)")
        return self

    @model_validator(mode="after")
    def _network_groups(self) -> ReinforceConfig:
        groups = self.network_groups
        if groups is not None and self.share_parameters:
            raise ValueError("give share_parameters (one network for all agents) or network_groups, not both")
        if isinstance(groups, list):
            if not groups or min(groups) < 0:
                raise ValueError(f"network_groups must be group indices >= 0, one per agent, got {groups}")
            unused = sorted(set(range(max(groups) + 1)) - set(groups))
            if unused:
                raise ValueError(f"network_groups must use every group 0..{max(groups)}; unused: {unused}")
        return self

    @field_validator("gamma")
    @classmethod
    def _gamma(cls, v: float) -> float:
        return _in_range("gamma", v, 0.0, 1.0)

    @field_validator("lr")
    @classmethod
    def _lr(cls, v: float) -> float:
        return _in_range("lr", v, 0.0, 1.0, low_open=True)

    @field_validator("adam_betas")
    @classmethod
    def _betas(cls, v: tuple[float, float]) -> tuple[float, float]:
        for i, beta in enumerate(v):
            _in_range(f"adam_betas[{i}]", beta, 0.0, 1.0, high_open=True)
        return v

    @field_validator("adam_eps")
    @classmethod
    def _adam_eps(cls, v: float) -> float:
        return _in_range("adam_eps", v, 0.0, 1.0, low_open=True)

    @field_validator("max_grad_norm")
    @classmethod
    def _max_grad_norm(cls, v: float | None) -> float | None:
        return None if v is None else _in_range("max_grad_norm", v, 0.0, math.inf, low_open=True)

    @field_validator("return_eps")
    @classmethod
    def _return_eps(cls, v: float) -> float:
        return _in_range("return_eps", v, 0.0, 1.0)

    @field_validator("t0")
    @classmethod
    def _t0(cls, v: float) -> float:
        return _in_range("t0", v, 1.0, 1000.0)

    @field_validator("episodes")
    @classmethod
    def _episodes(cls, v: int) -> int:
        if v < 1:
            raise ValueError(f"episodes must be >= 1, got {v}")
        return v


def _in_range(
    name: str, value: float, low: float, high: float, low_open: bool = False, high_open: bool = False
) -> float:
    value = float(value)
    ok = math.isfinite(value) or (high == math.inf and value == math.inf and not high_open)
    ok = ok and (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return value


# ------------------------------------------------------------------------------------------------------
# returns
def discounted_returns(rewards: np.ndarray, gamma: float | np.ndarray) -> np.ndarray:
    """G_t = r_t + gamma * G_{t+1} along axis 0 (time), in float64.

    Args:
        rewards: (T, ...) per-step total rewards.
        gamma: A scalar, or an array broadcastable against ``rewards[0]`` (e.g. one gamma per env column).
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    returns = np.empty_like(rewards)
    gamma = np.asarray(gamma, dtype=np.float64)
    running = np.zeros(rewards.shape[1:], dtype=np.float64)
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def normalize_returns(returns: Tensor | np.ndarray, eps: float | Tensor = 1.1e-7) -> Tensor:
    """(G - mean) / (std + eps) along dim 0 (time) for every column, in float32; std is unbiased (N - 1).

    With a single step the unbiased std is undefined; the result is then G - mean = 0.
    """
    g = torch.as_tensor(returns).to(torch.float32)
    centred = g - g.mean(dim=0, keepdim=True)
    if g.shape[0] < 2:
        return centred
    return centred / (g.std(dim=0, keepdim=True) + eps)


# ---------------------------------------------------------------------------------------------- optimisation
class StackedAdam:
    """Adam (PyTorch's update rule, no weight decay, no amsgrad) over stacked parameters (K, ...).

    Elementwise, so it equals K independent Adams; the learning rate may differ per network. Its state is
    tensors only (:meth:`state_dict`).

    Args:
        params: Stacked parameters with the same leading size K.
        lr: One learning rate, or one per network (K,).
        betas, eps: Adam's coefficients.
    """

    def __init__(
        self,
        params: Sequence[Tensor],
        lr: float | Sequence[float] = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        self.params = list(params)
        if not self.params:
            raise ValueError("StackedAdam needs at least one parameter")
        self.num_networks = int(self.params[0].shape[0])
        if any(p.shape[0] != self.num_networks for p in self.params):
            raise ValueError("all stacked parameters must have the same leading (network) size")
        lrs = np.broadcast_to(np.asarray(lr, dtype=np.float64), (self.num_networks,)).copy()
        self.lr = lrs
        self.betas = (float(betas[0]), float(betas[1]))
        self.eps = float(eps)
        self.steps = 0
        self.exp_avg = [torch.zeros_like(p, memory_format=torch.contiguous_format) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p, memory_format=torch.contiguous_format) for p in self.params]

    def zero_grad(self) -> None:
        """Drop every gradient (set to None)."""
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        """One Adam step of every network from the current gradients (a missing gradient counts as zero)."""
        self.steps += 1
        beta1, beta2 = self.betas
        bias1 = 1.0 - beta1**self.steps
        bias2_sqrt = math.sqrt(1.0 - beta2**self.steps)
        uniform = bool(np.all(self.lr == self.lr[0]))
        for p, m, v in zip(self.params, self.exp_avg, self.exp_avg_sq, strict=True):
            grad = p.grad if p.grad is not None else torch.zeros_like(p)
            m.lerp_(grad, 1.0 - beta1)
            v.mul_(beta2).addcmul_(grad, grad, value=1.0 - beta2)
            denom = (v.sqrt() / bias2_sqrt).add_(self.eps)
            if uniform:
                p.addcdiv_(m, denom, value=-float(self.lr[0]) / bias1)
            else:
                size = torch.as_tensor(-self.lr / bias1, dtype=p.dtype, device=p.device)
                size = size.reshape(-1, *([1] * (p.dim() - 1)))
                p.add_(m.mul(size).div_(denom))

    def state_dict(self) -> dict[str, Tensor]:
        """Tensors only: ``step`` (scalar int64), ``lr`` (K,) float64, ``exp_avg.i`` and ``exp_avg_sq.i``."""
        state: dict[str, Tensor] = {
            "step": torch.tensor(self.steps, dtype=torch.int64),
            "lr": torch.as_tensor(self.lr.copy(), dtype=torch.float64),
        }
        for i, (m, v) in enumerate(zip(self.exp_avg, self.exp_avg_sq, strict=True)):
            state[f"exp_avg.{i}"] = m.detach().clone()
            state[f"exp_avg_sq.{i}"] = v.detach().clone()
        return state

    def load_state_dict(self, state: Mapping[str, Tensor]) -> None:
        """Restore :meth:`state_dict` (shapes must match)."""
        expected = {"step", "lr"} | {
            f"{k}.{i}" for i in range(len(self.params)) for k in ("exp_avg", "exp_avg_sq")
        }
        if set(state) != expected:
            raise ValueError(
                f"optimizer state keys do not match: got {sorted(state)}, expected {sorted(expected)}"
            )
        lr = np.asarray(torch.as_tensor(state["lr"]).numpy(), dtype=np.float64)
        if lr.shape != (self.num_networks,):
            raise ValueError(f"optimizer lr has shape {lr.shape}, expected ({self.num_networks},)")
        for i, (m, v) in enumerate(zip(self.exp_avg, self.exp_avg_sq, strict=True)):
            for name, dest in ((f"exp_avg.{i}", m), (f"exp_avg_sq.{i}", v)):
                value = torch.as_tensor(state[name])
                if value.shape != dest.shape:
                    raise ValueError(
                        f"optimizer {name} has shape {tuple(value.shape)}, expected {tuple(dest.shape)}"
                    )
                dest.copy_(value)
        self.steps = int(torch.as_tensor(state["step"]).item())
        self.lr = lr.copy()


@torch.no_grad()
def grad_norms(params: Sequence[Tensor]) -> Tensor:
    """Per-network L2 norm (K,) of the gradients of stacked parameters (missing gradients count as zero)."""
    per_param = [p.grad.reshape(p.shape[0], -1).norm(dim=1) for p in params if p.grad is not None]
    if not per_param:
        return torch.zeros(params[0].shape[0], dtype=params[0].dtype, device=params[0].device)
    return torch.stack(per_param).norm(dim=0)


@torch.no_grad()
def clip_grad_norms_(
    params: Sequence[Tensor], max_norm: float | Sequence[float] | np.ndarray | None
) -> Tensor:
    """Clip each network's gradient to norm ``max_norm`` (like ``clip_grad_norm_`` applied per network).

    Args:
        params: Stacked parameters (K, ...).
        max_norm: One max norm, one per network (K,), or None (no clipping; norms are still returned).

    Returns:
        The per-network norms (K,) before clipping.
    """
    norms = grad_norms(params)
    if max_norm is None:
        return norms
    limit = torch.as_tensor(
        np.broadcast_to(np.asarray(max_norm, dtype=np.float64), norms.shape).copy(),
        dtype=norms.dtype,
        device=norms.device,
    )
    coef = torch.clamp(limit / (norms + 1e-6), max=1.0)
    if bool((coef < 1.0).any()):
        for p in params:
            if p.grad is not None:
                p.grad.mul_(coef.reshape(-1, *([1] * (p.dim() - 1))))
    return norms


@dataclass
class PackedSamples:
    """An update's samples without repeated all-zero observations, in columns of equal length.

    Each agent (member) keeps its samples with a non-zero observation; all its samples with the all-zero
    observation (tagged steps) become ONE item, the zero observation, whose weight vector holds, for each
    action a, the sum of the weights of the zero samples that took a. Since
    ``sum_t w_t * log pi(a_t | 0) = sum_a W_a * log pi(a | 0)``, the loss and its gradient are those of the
    plain samples (up to float summation order). The items of one network are laid out in ``columns``
    columns of ``length`` items each (the last one padded with zero observations of zero weight, which
    contribute exactly nothing), so that networks with different numbers of items share one grouped forward
    (:meth:`~ctma.learn.networks.BatchedTeamPolicy.forward_groups`).

    Attributes:
        observations: (L, G, ...) the items, in the dtype and layout of the samples.
        weights: (L, G, A): each item's coefficient of -log pi per action (the samples' weight dtype).
        temperatures: (L, G): each item's temperature (1 for padding).
        networks: int64 (G,): the network of each column.
        items: The number of items (non-padding) over all columns.
    """

    observations: Tensor
    weights: Tensor
    temperatures: Tensor
    networks: Tensor
    items: int

    def to(self, device: torch.device) -> PackedSamples:
        """The same samples on ``device``."""
        return PackedSamples(
            self.observations.to(device),
            self.weights.to(device),
            self.temperatures.to(device),
            self.networks.to(device),
            self.items,
        )


def pack_samples(
    observations: Tensor,
    actions: Tensor,
    weights: Tensor,
    temperatures: Tensor,
    members_per_network: int,
    num_actions: int,
    length: int = 32,
    member_networks: Tensor | None = None,
) -> PackedSamples:
    """Collapse each member's all-zero observations into one item and lay the items out by network.

    Args:
        observations: (S, M, ...) samples (packed uint8 or float).
        actions: int64 (S, M).
        weights: (S, M), the coefficient of -log pi(a|s) of each sample (float32, or the policy's dtype).
        temperatures: (M,) one temperature per member.
        members_per_network: p: members m * p .. m * p + p - 1 share network m.
        num_actions: A.
        length: Items per column (L); the last column of a network is padded.
        member_networks: Instead of ``members_per_network``, int64 (M,) the network of each member
            (:attr:`~ctma.learn.networks.BatchedTeamPolicy.member_networks`).
    """
    samples, members = actions.shape
    network_of, num_networks = _network_of(members, members_per_network, member_networks)
    flat = observations.reshape(samples, members, -1)
    nonzero = flat.ne(0).any(dim=-1)  # (S, M)
    # Per member, the summed weight per action of its all-zero samples (accumulated in float64).
    zero_weights = torch.zeros(members, num_actions, dtype=torch.float64)
    zero_weights.scatter_add_(1, actions.t(), torch.where(nonzero, 0.0, weights.to(torch.float64)).t())
    sample_s, sample_m = nonzero.nonzero(as_tuple=True)  # row-major: by step, then member
    zero_m = (~nonzero).any(dim=0).nonzero(as_tuple=True)[0]
    member = torch.cat([sample_m, zero_m])
    step = torch.cat([sample_s, torch.full_like(zero_m, -1)])  # -1: the member's zero item
    order = torch.argsort(network_of[member], stable=True)
    member, step = member[order], step[order]
    column, slot, total, networks = _column_layout(network_of[member], num_networks, length)

    obs = torch.zeros((length, total, *observations.shape[2:]), dtype=observations.dtype)
    dtype = weights.dtype
    coef = torch.zeros((length, total, num_actions), dtype=dtype)
    temps = torch.ones((length, total), dtype=dtype)
    is_sample = step >= 0
    s, m, c, j = step[is_sample], member[is_sample], column[is_sample], slot[is_sample]
    obs[j, c] = observations[s, m]
    coef[j, c, actions[s, m]] = weights[s, m]
    zero = ~is_sample
    coef[slot[zero], column[zero]] = zero_weights[member[zero]].to(dtype)
    temps[slot, column] = temperatures.to(dtype)[member]
    return PackedSamples(obs, coef, temps, networks, int(len(member)))


def _network_of(members: int, members_per_network: int, member_networks: Tensor | None) -> tuple[Tensor, int]:
    """int64 (M,) the network of each member and the number of networks: consecutive blocks of
    ``members_per_network`` members, or the given mapping."""
    if member_networks is not None:
        index = torch.as_tensor(member_networks, dtype=torch.int64).cpu()
        if index.shape != (members,):
            raise ValueError(f"member_networks must be ({members},), got {tuple(index.shape)}")
        return index, int(index.max()) + 1
    return torch.arange(members) // members_per_network, members // members_per_network


def _column_layout(network: Tensor, num_networks: int, length: int) -> tuple[Tensor, Tensor, int, Tensor]:
    """Items sorted by network -> (column, slot) of each item, the number of columns and each column's network:
    a network's items fill ``ceil(count / length)`` consecutive columns of ``length`` slots."""
    counts = torch.bincount(network, minlength=num_networks)
    columns = (counts + length - 1) // length
    first_item = torch.cumsum(counts, 0) - counts
    first_column = torch.cumsum(columns, 0) - columns
    rank = torch.arange(len(network)) - first_item[network]
    column = first_column[network] + rank // length
    slot = rank % length
    networks = torch.repeat_interleave(torch.arange(num_networks), columns)
    return column, slot, int(columns.sum()), networks


def pack_unique_samples(
    observations: Tensor,
    actions: Tensor,
    weights: Tensor,
    temperatures: Tensor,
    members_per_network: int,
    num_actions: int,
    length: int = 32,
    member_networks: Tensor | None = None,
) -> PackedSamples:
    """Collapse every repeated observation of a member into one item (:func:`pack_samples` collapses only the
    all-zero one) and lay the items out by network.

    ``sum_t w_t * log pi(a_t | s_t)`` over a member's samples equals ``sum_s sum_a W_{s,a} * log pi(a | s)`` over
    its distinct observations s, with ``W_{s,a}`` the summed weights of its samples that saw s and took a: the
    loss and its gradient are the plain samples' in exact arithmetic (the float summation order differs). Early
    in training an agent often sees the same view again (standing still, facing a wall, tagged); those samples
    are evaluated once. Items are ordered by (network, member, observation bytes): deterministic.

    Args: as :func:`pack_samples` (observations packed uint8 or float; equal observations are equal bytes).
    """
    samples, members = actions.shape
    network_of, num_networks = _network_of(members, members_per_network, member_networks)
    flat = observations.reshape(samples, members, -1).transpose(0, 1).contiguous()  # (M, S, F): member-major
    rows = flat.reshape(members * samples, -1).view(torch.uint8).numpy()
    keyed = np.empty((len(rows), rows.shape[1] + 4), dtype=np.uint8)
    keyed[:, :4] = np.repeat(np.arange(members, dtype=">u4"), samples).view(np.uint8).reshape(-1, 4)
    keyed[:, 4:] = rows  # the member's index first (big-endian: byte order sorts as the number does)
    keys = keyed.view(np.dtype((np.void, keyed.shape[1]))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    item_of_sample = torch.from_numpy(inverse.reshape(-1).astype(np.int64))  # row m * S + s -> its item
    first_row = torch.from_numpy(first.astype(np.int64))
    member = first_row // samples  # items are sorted by member, then by observation bytes
    step = first_row % samples
    # Per item, the summed weight per action of its samples (accumulated in float64).
    taken = actions.t().reshape(-1)
    item_weights = torch.zeros(len(first) * num_actions, dtype=torch.float64)
    item_weights.scatter_add_(0, item_of_sample * num_actions + taken, weights.t().reshape(-1).to(torch.float64))
    if member_networks is not None:  # items sorted by member become sorted by network (stable)
        order = torch.argsort(network_of[member], stable=True)
        member, step = member[order], step[order]
        item_weights = item_weights.reshape(-1, num_actions)[order].reshape(-1)
    column, slot, total, networks = _column_layout(network_of[member], num_networks, length)
    dtype = weights.dtype
    obs = torch.zeros((length, total, *observations.shape[2:]), dtype=observations.dtype)
    obs[slot, column] = observations[step, member]
    coef = torch.zeros((length, total, num_actions), dtype=dtype)
    coef[slot, column] = item_weights.reshape(-1, num_actions).to(dtype)
    temps = torch.ones((length, total), dtype=dtype)
    temps[slot, column] = temperatures.to(dtype)[member]
    return PackedSamples(obs, coef, temps, networks, int(len(first)))


def policy_gradient_step(
    policy: BatchedTeamPolicy,
    optimizer: StackedAdam,
    observations: Tensor | np.ndarray,
    actions: Tensor | np.ndarray,
    weights: Tensor | np.ndarray,
    temperatures: Tensor | float,
    max_grad_norm: float | Sequence[float] | np.ndarray | None = None,
    chunk_samples: int = 512,
    *,
    dedup_tagged: bool = False,
    dedup_observations: bool = False,
    column_length: int = 32,
) -> tuple[Tensor, Tensor]:
    """One REINFORCE update of every network: loss = sum over samples of -log pi_T(a|s) * weight.

    The log-probabilities are recomputed in batched forwards over chunks of the stored samples (their
    gradients accumulate: the loss is a sum), then each network's gradient is clipped and Adam steps once.
    With ``dedup_tagged`` each member's all-zero observations are evaluated once (:func:`pack_samples`): the
    same loss and gradient up to float summation order, with less work when many steps are tagged.

    Args:
        policy: The stacked policy (M members).
        optimizer: Adam over ``policy``'s stacked parameters.
        observations: Batch-major samples (S, M, W, D) packed uint8 or (S, M, 7, W, D) float.
        actions: (S, M) the actions taken.
        weights: (S, M) the coefficient of -log pi of each sample (the normalised return, times 1/B when the B
            episodes of an update are averaged).
        temperatures: A scalar or one temperature per member (M,).
        max_grad_norm: Per-network clip (a scalar, one per network, or None).
        chunk_samples: Samples (over all members) per forward/backward chunk; bounds memory.
        dedup_tagged: Evaluate each member's all-zero observation once (see above).
        dedup_observations: With ``dedup_tagged``, evaluate every repeated observation of a member once
            (:func:`pack_unique_samples`): the same maths, other float rounding.
        column_length: With ``dedup_tagged``, items per column of the packed layout (:func:`pack_samples`).

    Returns:
        (grad_norms (K,) before clipping, loss per network (K,)).
    """
    params = [p for _, p in policy.stacked_parameters()]
    device, dtype = params[0].device, params[0].dtype
    obs = torch.as_tensor(observations)
    acts = torch.as_tensor(actions, dtype=torch.int64)
    w = torch.as_tensor(weights).to(dtype)
    samples, members = acts.shape
    if obs.shape[:2] != (samples, members) or w.shape != (samples, members):
        raise ValueError(
            f"observations {tuple(obs.shape)}, actions {tuple(acts.shape)} and weights {tuple(w.shape)} "
            "must share their leading (samples, members) shape"
        )
    if dedup_tagged:
        temps = torch.as_tensor(temperatures, dtype=dtype).cpu().expand(members)
        pack = pack_unique_samples if dedup_observations else pack_samples
        packed = pack(
            obs.cpu(),
            acts.cpu(),
            w.cpu(),
            temps,
            policy.members_per_network,
            policy.num_actions,
            column_length,
            member_networks=policy.member_networks,
        ).to(device)
        optimizer.zero_grad()
        network_loss = _packed_backward(policy, packed, max(1, chunk_samples // column_length))
        norms = clip_grad_norms_(params, max_grad_norm)
        optimizer.step()
        return norms, network_loss
    temps = torch.as_tensor(temperatures, dtype=dtype).to(device)
    temps = temps.reshape(1, -1, 1) if temps.dim() else temps
    obs, acts, w = obs.to(device), acts.to(device), w.to(device)
    optimizer.zero_grad()
    step = max(1, chunk_samples // members)
    member_loss = torch.zeros(members, dtype=dtype, device=device)
    for start in range(0, samples, step):
        stop = min(samples, start + step)
        logits = policy.forward_batch_major(obs[start:stop])  # (s, M, A)
        log_probs = torch.log_softmax(logits / temps, dim=-1)
        taken = log_probs.gather(-1, acts[start:stop].unsqueeze(-1)).squeeze(-1)
        loss = -(taken * w[start:stop]).sum(dim=0)  # (M,)
        loss.sum().backward()
        member_loss += loss.detach()
    norms = clip_grad_norms_(params, max_grad_norm)
    optimizer.step()
    if policy.member_networks is None:
        network_loss = member_loss.reshape(policy.num_networks, policy.members_per_network).sum(dim=1)
    else:
        network_loss = torch.zeros(policy.num_networks, dtype=dtype, device=device)
        network_loss.index_add_(0, policy.member_networks.to(device), member_loss)
    return norms, network_loss


def _packed_backward(policy: BatchedTeamPolicy, packed: PackedSamples, columns_per_chunk: int) -> Tensor:
    """Accumulate the gradient of the packed samples' loss, chunk by chunk; return the loss per network."""
    network_loss = torch.zeros(policy.num_networks, dtype=torch.float64, device=packed.networks.device)
    total = packed.networks.shape[0]
    for start in range(0, total, columns_per_chunk):
        cols = slice(start, min(total, start + columns_per_chunk))
        nets = packed.networks[cols]
        logits = policy.forward_groups(packed.observations[:, cols], nets)  # (L, g, A)
        log_probs = torch.log_softmax(logits / packed.temperatures[:, cols].unsqueeze(-1), dim=-1)
        loss = -(log_probs * packed.weights[:, cols]).sum(dim=(0, 2))  # (g,)
        loss.sum().backward()
        network_loss.index_add_(0, nets, loss.detach().to(torch.float64))
    return network_loss.to(packed.weights.dtype)


def make_optimizer(
    policy: BatchedTeamPolicy,
    lr: float | Sequence[float],
    betas: tuple[float, float] = (0.9, 0.999),
    eps: float = 1e-8,
) -> StackedAdam:
    """A :class:`StackedAdam` over ``policy``'s stacked parameters (in ``stacked_parameters`` order)."""
    return StackedAdam([p for _, p in policy.stacked_parameters()], lr=lr, betas=betas, eps=eps)


__all__ = [
    "NORM_KINDS",
    "PackedSamples",
    "ReinforceConfig",
    "StackedAdam",
    "clip_grad_norms_",
    "discounted_returns",
    "grad_norms",
    "make_optimizer",
    "normalize_returns",
    "pack_samples",
    "pack_unique_samples",
    "policy_gradient_step",
]
