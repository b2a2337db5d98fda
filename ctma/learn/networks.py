"""The paper's policy network, one agent at a time and as one batched module for many independent agents.

The network (docs/crossing.md, "How the original trained"): input (7, 10, 20) = (layers, lateral, depth);

    conv 7->16 k3 s1 p1 -> norm -> ReLU -> conv 16->16 k4 s2 p1 -> norm -> ReLU
    -> conv 16->16 k3 s1 p0 -> norm -> ReLU -> flatten (16 x 3 x 8 = 384) -> linear 384->8

and the policy is ``softmax(logits / temperature)``. The original used BatchNorm2d in train mode on batches of
one observation, which normalises each channel of each sample over its H x W positions with the biased
variance: that is instance normalisation with a learned per-channel scale and shift (``norm="instance"``), and
it stays exact when many samples are batched. PyTorch 0.4 initialised the scale from U(0, 1) and the shift at
0; conv and linear weights and biases are U(-1/sqrt(fan_in), 1/sqrt(fan_in)) (PyTorch's defaults).
``norm="none"`` drops the layers.

**Constant channels** (``stable_norm``, default on). A tagged agent observes all zeros. Mathematically every
normalised channel of such a sample is then 0 and each norm outputs its shift beta (same section). In float
arithmetic a channel holding a constant c != 0 normalises to a tiny constant of arbitrary sign (the computed
mean differs from c by rounding), so rounding decides whether the whole channel passes the ReLU, and the
gradients of the norm shifts (sums over all positions) become large noise that depends on the kernel computing
the mean (in a 40-step episode with many tagged steps it dominated the gradient norm: ~980 against ~17
computed exactly). ``stable_norm`` makes these cases exact:

* the conv biases in front of a norm are not applied: the norm cancels them exactly, so their true gradient is
  0, while the computed one is rounding noise that Adam (which divides by the gradient's magnitude) would turn
  into steps of about ``lr`` in random directions. They stay parameters (the original's layout, for
  checkpoints) and keep their initial values. An all-zero input then gives exactly-zero channels through the
  padded convolutions, which every norm maps to beta exactly;
* after the unpadded third convolution (a constant input gives a constant output there) each channel's first
  value is subtracted before normalising -- a shift the normalisation is invariant to.

Every implementation (batched, per-agent, float64) then agrees to float rounding. ``stable_norm=False`` keeps
the plain computation (the original had such noise too, from its own GPU kernels, which cannot be reproduced
bit for bit).

Two forms:

* :class:`PaperPolicy` — a plain ``nn.Module`` for one agent: the readable reference.
* :class:`BatchedTeamPolicy` — M independent networks with stacked parameters, evaluated as ONE batched call
  for all networks and all samples: grouped convolutions (``groups = number of networks``) with per-sample
  group normalisation. It accepts float observations (M, B, 7, W, D) or packed uint8 ones (M, B, W, D) (bit k
  = layer k), which are unpacked inside. Member m's initial parameters come from its own seeded generator
  (:func:`policy_generator`), so they do not depend on M, and equal those of ``PaperPolicy`` built from the
  same generator.

Layers that are zero in every sample of a batch (e.g. rivers, banned zone, other teams in the paper's games)
contribute exactly nothing to the first convolution and get exactly zero weight gradients, so the batched
module skips them; results match the full computation to float rounding.

**Shapes come from the game.** The sizes above are the Crossing's (7 layers, 8 actions, a 10 x 20 view). Every
size is a parameter (``in_layers``, ``num_actions``, ``view_width``, ``view_depth``): a trainer reads them from
the game it trains on (:func:`ctma.sims.protocol.game_shapes`), and :func:`check_shapes` refuses bad ones in one
line. Two choices make the network fit any game:

* **Layers.** Observations come *packed* — an integer per cell, bit k = layer k — or *unpacked*, one channel
  per layer (``(..., L, W, D)`` of any real dtype, e.g. a game whose layers are not 0/1). ``uint8`` is the fast
  path for up to 8 layers (the Crossing's engine packs that way, and a rollout stores one byte per cell);
  more layers pack into ``int16``, ``int32`` or ``int64`` (up to 16, 32 or 64 layers; the unsigned types are
  read as the signed ones of their size), which keeps a stored rollout ``L / 8`` times smaller than the
  unpacked layers and unpacks with the same shift-and-mask. A game may hand out either form.
* **Small views.** The stride-2 ``conv2`` halves each side, and the unpadded ``conv3`` takes two more cells
  off: a side of fewer than :data:`PAPER_MIN_SIDE` (8) cells would leave fewer than 2 positions (7 leaves 1,
  and a 1 x 1 channel under a norm carries no information, or fails at batch size one). Along such a side
  ``conv2`` strides 1 with padding 2 instead (``s -> s + 1 -> s - 1``), so every side of at least
  :data:`MIN_VIEW_SIDE` (3) cells keeps at least 2 positions after every norm. The kernels, and so the
  parameter shapes apart from the head and the order of the initial draws, are the paper's for every view;
  sides of 8 cells or more (the Crossing's 10 x 20) get exactly the paper's network.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypedDict

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ctma.seeding import torch_generator
from ctma.sims.protocol import game_shapes

NormKind = Literal["instance", "none"]
NORM_KINDS = ("instance", "none")
NORM_EPS = 1e-5
NUM_LAYERS = 7
"""The paper's (the Crossing's) observation layers: the default of the network classes, not of a game."""
NUM_ACTIONS = 8
"""The paper's (the Crossing's) action count."""
VIEW_WIDTH = 10
"""The paper's (the Crossing's) view: 10 cells across ..."""
VIEW_DEPTH = 20
"""... and 20 deep."""
HIDDEN = 16
MIN_VIEW_SIDE = 3
"""The smallest view side the network takes: every side keeps >= 2 positions after every convolution."""
MIN_ACTIONS = 2
"""The fewest actions a policy chooses between (with one there is nothing to learn)."""
PAPER_MIN_SIDE = 8
"""The smallest side along which the paper's stride-2 ``conv2`` leaves >= 2 positions after ``conv3``."""

# (name, kernel) of the three convolutions; their strides and paddings come from the view (:func:`conv_layers`).
_KERNELS = (("conv1", 3), ("conv2", 4), ("conv3", 3))
_PACKED_BITS = {torch.uint8: 8, torch.int16: 16, torch.int32: 32, torch.int64: 64}
"""The integer dtypes packed observations may have, and the layers each holds (bit k = layer k)."""
_SIGNED_OF = {torch.uint16: torch.int16, torch.uint32: torch.int32, torch.uint64: torch.int64}
"""Unsigned packings are read through the signed type of their size: ``(x >> k) & 1`` is the same bit."""


@dataclass(frozen=True)
class ConvLayer:
    """One convolution of the network: its name, square kernel and per-side (width, depth) stride and padding."""

    name: str
    kernel: int
    stride: tuple[int, int]
    padding: tuple[int, int]


def _conv_out(size: int, kernel: int, stride: int, padding: int) -> int:
    return (size + 2 * padding - kernel) // stride + 1


def _conv2_side(side: int) -> tuple[int, int]:
    """(stride, padding) of ``conv2`` along a side of ``side`` cells: the paper's (2, 1) where it leaves >= 2
    positions after ``conv3``, else (1, 2) (see "Small views" in the module doc)."""
    return (2, 1) if side >= PAPER_MIN_SIDE else (1, 2)


def conv_layers(view_width: int = VIEW_WIDTH, view_depth: int = VIEW_DEPTH) -> tuple[ConvLayer, ...]:
    """The three convolutions for a ``view_width`` x ``view_depth`` view (the paper's for sides >= 8).

    Raises:
        ValueError: If a side is below :data:`MIN_VIEW_SIDE` (one line naming the smallest view taken).
    """
    check_view(view_width, view_depth)
    (sw, pw), (sd, pd) = _conv2_side(view_width), _conv2_side(view_depth)
    return (
        ConvLayer("conv1", 3, (1, 1), (1, 1)),
        ConvLayer("conv2", 4, (sw, sd), (pw, pd)),
        ConvLayer("conv3", 3, (1, 1), (0, 0)),
    )


def check_view(view_width: int, view_depth: int) -> None:
    """Raise a one-line ``ValueError`` unless both sides are integers >= :data:`MIN_VIEW_SIDE`."""
    for name, side in (("view_width", view_width), ("view_depth", view_depth)):
        if isinstance(side, bool) or not isinstance(side, (int, np.integer)):
            raise ValueError(f"{name} must be an integer number of cells, got {side!r}")
    if min(view_width, view_depth) < MIN_VIEW_SIDE:
        raise ValueError(
            f"a {view_width}x{view_depth} view is too small for the paper's network: it takes views from "
            f"{MIN_VIEW_SIDE}x{MIN_VIEW_SIDE} up (both view_width and view_depth >= {MIN_VIEW_SIDE})"
        )


def check_shapes(in_layers: int, num_actions: int, view_width: int, view_depth: int) -> None:
    """Raise a one-line ``ValueError`` naming the first size the network cannot take and what it takes.

    The network takes >= 1 observation layer, >= :data:`MIN_ACTIONS` actions and views from
    :data:`MIN_VIEW_SIDE` x :data:`MIN_VIEW_SIDE` up.
    """
    for name, value, low, why in (
        ("in_layers", in_layers, 1, "the observation layers"),
        ("num_actions", num_actions, MIN_ACTIONS, "a policy chooses between actions"),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low} ({why}), got {value!r}")
    check_view(view_width, view_depth)


def feature_shape(view_width: int = VIEW_WIDTH, view_depth: int = VIEW_DEPTH) -> tuple[int, int]:
    """Spatial shape after the three convolutions ((3, 8) for the paper's 10 x 20 view; >= 2 x 2 for any view
    the network takes, see "Small views" in the module doc).

    Raises:
        ValueError: If a side is below :data:`MIN_VIEW_SIDE`.
    """
    w, d = view_width, view_depth
    for layer in conv_layers(view_width, view_depth):
        w = _conv_out(w, layer.kernel, layer.stride[0], layer.padding[0])
        d = _conv_out(d, layer.kernel, layer.stride[1], layer.padding[1])
    return w, d


def packed_capacity(dtype: torch.dtype) -> int | None:
    """The layers a packed observation of ``dtype`` holds (8 for uint8, 16 / 32 / 64 for the wider integers), or
    None if ``dtype`` is not a packing."""
    return _PACKED_BITS.get(_SIGNED_OF.get(dtype, dtype))


def observations_tensor(obs: np.ndarray | Tensor) -> Tensor:
    """Observations as a tensor the network reads: unsigned wide packings are viewed as their signed type
    (torch shifts those), everything else is kept as it is (no copy)."""
    if isinstance(obs, np.ndarray):
        if obs.dtype in (np.uint16, np.uint32, np.uint64):
            obs = obs.view(f"int{obs.dtype.itemsize * 8}")
        return torch.from_numpy(np.ascontiguousarray(obs))
    signed = _SIGNED_OF.get(obs.dtype)
    return obs if signed is None else obs.view(signed)


class NetworkSizes(TypedDict):
    """A network's sizes, as keyword arguments of :class:`PaperPolicy` and :class:`BatchedTeamPolicy`."""

    in_layers: int
    num_actions: int
    view_width: int
    view_depth: int


def game_network_sizes(game: Any) -> NetworkSizes:
    """The network sizes a game declares (``in_layers``, ``num_actions``, ``view_width``, ``view_depth``), as
    keyword arguments of :class:`PaperPolicy` and :class:`BatchedTeamPolicy`.

    Args:
        game: A game config or a batched sim (see :func:`ctma.sims.protocol.game_shapes`).

    Raises:
        ValueError: In one line naming the game, if it declares shapes the protocol or this network does not
            take (e.g. ``GridConfig: a 2x2 view is too small for the paper's network: it takes views from 3x3
            up ...``).
    """
    shapes = game_shapes(game)
    sizes = NetworkSizes(
        in_layers=shapes.observation_layers,
        num_actions=shapes.num_actions,
        view_width=shapes.view_width,
        view_depth=shapes.view_depth,
    )
    try:
        check_shapes(**sizes)
    except ValueError as error:
        config = getattr(game, "config", None)
        raise ValueError(f"{type(game if config is None else config).__name__}: {error}") from None
    return sizes


def unpack_layers(obs: np.ndarray, num_layers: int, packed: bool) -> np.ndarray:
    """Float32 ``(..., L, W, D)`` layers of observations: packed ``(..., W, D)`` integers (bit k = layer k) are
    unpacked, unpacked ones are cast. The input of :class:`PaperPolicy`."""
    array = np.asarray(obs)
    if not packed:
        return array.astype(np.float32)
    if array.dtype.kind == "u" and array.dtype.itemsize > 1:
        array = array.view(f"int{array.dtype.itemsize * 8}")  # as observations_tensor reads them
    shifts = np.arange(num_layers, dtype=array.dtype).reshape(num_layers, 1, 1)
    return ((array[..., None, :, :] >> shifts) & 1).astype(np.float32)


def policy_generator(seed: int, network: int = 0) -> torch.Generator:
    """The torch Generator that initialises network ``network`` of the policy seeded ``seed``."""
    return torch_generator(seed, "policy", network)


def _check_norm(norm: str) -> None:
    if norm not in NORM_KINDS:
        raise ValueError(f"norm must be one of {NORM_KINDS}, got {norm!r}")


def parameter_shapes(
    norm: NormKind = "instance",
    in_layers: int = NUM_LAYERS,
    num_actions: int = NUM_ACTIONS,
    view_width: int = VIEW_WIDTH,
    view_depth: int = VIEW_DEPTH,
) -> dict[str, tuple[int, ...]]:
    """Parameter names (``PaperPolicy.state_dict`` keys) and shapes of one network, in initialisation
    order."""
    _check_norm(norm)
    check_shapes(in_layers, num_actions, view_width, view_depth)
    fw, fd = feature_shape(view_width, view_depth)
    shapes: dict[str, tuple[int, ...]] = {}
    in_ch = in_layers
    for i, (name, k) in enumerate(_KERNELS, 1):
        shapes[f"{name}.weight"] = (HIDDEN, in_ch, k, k)
        shapes[f"{name}.bias"] = (HIDDEN,)
        if norm == "instance":
            shapes[f"norm{i}.weight"] = (HIDDEN,)
            shapes[f"norm{i}.bias"] = (HIDDEN,)
        in_ch = HIDDEN
    shapes["head.weight"] = (num_actions, HIDDEN * fw * fd)
    shapes["head.bias"] = (num_actions,)
    return shapes


def init_parameters(
    generator: torch.Generator,
    norm: NormKind = "instance",
    in_layers: int = NUM_LAYERS,
    num_actions: int = NUM_ACTIONS,
    view_width: int = VIEW_WIDTH,
    view_depth: int = VIEW_DEPTH,
) -> dict[str, Tensor]:
    """Initial parameters of one network drawn from ``generator`` (PyTorch 0.4's defaults, see module doc).

    Draw order: for each conv, weight then bias then the norm scale; then the head's weight and bias. Weights
    use ``kaiming_uniform_(a=sqrt(5))`` (= U(-1/sqrt(fan_in), 1/sqrt(fan_in))), biases U(-1/sqrt(fan_in),
    1/sqrt(fan_in)), norm scales U(0, 1), norm shifts 0.
    """
    params: dict[str, Tensor] = {}
    for name, shape in parameter_shapes(norm, in_layers, num_actions, view_width, view_depth).items():
        tensor = torch.empty(shape)
        module, kind = name.split(".")
        if module.startswith("norm"):
            if kind == "weight":
                tensor.uniform_(0.0, 1.0, generator=generator)
            else:
                tensor.zero_()
        elif kind == "weight":
            nn.init.kaiming_uniform_(tensor, a=math.sqrt(5), generator=generator)
        else:
            fan_in = math.prod(params[f"{module}.weight"].shape[1:])
            bound = 1.0 / math.sqrt(fan_in)
            tensor.uniform_(-bound, bound, generator=generator)
        params[name] = tensor
    return params


class ShiftedInstanceNorm2d(nn.InstanceNorm2d):
    """``InstanceNorm2d`` applied to ``x - x[..., :1, :1]``: the same function, but a constant channel
    normalises to exactly 0 (see "Constant channels" in the module doc)."""

    def forward(self, x: Tensor) -> Tensor:
        return super().forward(x - x[:, :, :1, :1])


class PaperPolicy(nn.Module):
    """The paper's CNN for one agent (the readable reference for :class:`BatchedTeamPolicy`).

    Args:
        seed: Root seed; the parameters are drawn from ``policy_generator(seed, network)``.
        network: Index of the network under ``seed`` (agent i of a team uses ``network=i``).
        generator: Draw the parameters from this generator instead of ``seed``/``network``.
        norm: ``"instance"`` (the original's train-mode BatchNorm on batch 1) or ``"none"``.
        stable_norm: Normalise constant channels to exactly 0 (see the module doc).
        in_layers, num_actions, view_width, view_depth: Input and output sizes (the paper: 7, 8, 10, 20; a
            trainer takes a game's from :func:`ctma.sims.protocol.game_shapes`). ``conv2``'s stride and padding
            follow the view (see "Small views" in the module doc).

    Raises:
        ValueError: For sizes the network cannot take (:func:`check_shapes`), in one line.
    """

    def __init__(
        self,
        seed: int = 0,
        network: int = 0,
        *,
        generator: torch.Generator | None = None,
        norm: NormKind = "instance",
        stable_norm: bool = True,
        in_layers: int = NUM_LAYERS,
        num_actions: int = NUM_ACTIONS,
        view_width: int = VIEW_WIDTH,
        view_depth: int = VIEW_DEPTH,
    ) -> None:
        super().__init__()
        _check_norm(norm)
        check_shapes(in_layers, num_actions, view_width, view_depth)
        self.norm_kind = norm
        conv1, conv2, conv3 = conv_layers(view_width, view_depth)
        self.conv1 = nn.Conv2d(in_layers, HIDDEN, conv1.kernel, stride=conv1.stride, padding=conv1.padding)
        self.conv2 = nn.Conv2d(HIDDEN, HIDDEN, conv2.kernel, stride=conv2.stride, padding=conv2.padding)
        self.conv3 = nn.Conv2d(HIDDEN, HIDDEN, conv3.kernel, stride=conv3.stride, padding=conv3.padding)
        if norm == "instance":
            # With stable_norm the norm after the unpadded conv3 is shifted (see "Constant channels").
            self.norm1 = nn.InstanceNorm2d(HIDDEN, eps=NORM_EPS, affine=True)
            self.norm2 = nn.InstanceNorm2d(HIDDEN, eps=NORM_EPS, affine=True)
            self.norm3 = (ShiftedInstanceNorm2d if stable_norm else nn.InstanceNorm2d)(
                HIDDEN, eps=NORM_EPS, affine=True
            )
        else:
            self.norm1 = self.norm2 = self.norm3 = nn.Identity()
        fw, fd = feature_shape(view_width, view_depth)
        self.head = nn.Linear(HIDDEN * fw * fd, num_actions)
        if generator is None:
            generator = policy_generator(seed, network)
        initial = init_parameters(generator, norm, in_layers, num_actions, view_width, view_depth)
        self.load_state_dict(initial)

        # With stable_norm the norms cancel the conv biases exactly; they are not applied (see the module
        # doc).
        self.conv_bias = not (norm == "instance" and stable_norm)

    def _conv(self, conv: nn.Conv2d, x: Tensor) -> Tensor:
        return F.conv2d(x, conv.weight, conv.bias if self.conv_bias else None, conv.stride, conv.padding)

    def forward(self, obs: Tensor) -> Tensor:
        """Logits (B, num_actions) of float observations (B, in_layers, W, D)."""
        h = torch.relu(self.norm1(self._conv(self.conv1, obs)))
        h = torch.relu(self.norm2(self._conv(self.conv2, h)))
        h = torch.relu(self.norm3(self._conv(self.conv3, h)))
        return self.head(h.flatten(1))

    def log_probs(self, obs: Tensor, temperature: float = 1.0) -> Tensor:
        """Log-probabilities (B, num_actions) of the temperature-scaled softmax."""
        return torch.log_softmax(self(obs) / temperature, dim=-1)


_SHIFTS = torch.arange(8, dtype=torch.uint8)


def active_layers(obs: Tensor | np.ndarray, packed: bool, num_layers: int = NUM_LAYERS) -> list[int]:
    """Indices of the observation layers that are non-zero somewhere in ``obs`` (at least one index).

    Packed observations may be any packing (:func:`packed_capacity`); a signed one's top bit is read as a layer
    too (Python's ``>>`` of a negative int keeps two's-complement bits).
    """
    if packed:
        array = obs.numpy() if isinstance(obs, Tensor) else np.asarray(obs)
        bits = int(np.bitwise_or.reduce(array.reshape(-1))) if array.size else 0
        layers = [k for k in range(num_layers) if bits >> k & 1]
    else:
        tensor = torch.as_tensor(obs)
        dims = [d for d in range(tensor.dim()) if d != tensor.dim() - 3]
        present = (
            tensor.detach().ne(0).amax(dim=dims)
            if tensor.numel()
            else torch.zeros(num_layers, dtype=torch.bool)
        )
        layers = [k for k, p in enumerate(present.tolist()) if p]
    return layers or [0]


class BatchedTeamPolicy(nn.Module):
    """M independent copies of the paper's network with stacked parameters, evaluated in one batched call.

    Members are the agents (of one or several training runs). Without sharing each member has its own network;
    with ``members_per_network = p > 1`` consecutive blocks of p members share one network
    (``share_parameters`` gives one network for all members). ``member_networks`` maps members to networks
    freely instead (one network per team or per role, of any sizes, in any order). Stacked parameters have a
    leading network axis of size ``num_networks``.

    Args:
        num_members: M, the number of agents the policy acts for.
        seed: Root seed of every network: network k is initialised from ``policy_generator(seed, k)``.
        seeds: Instead of ``seed``, one root seed per block of consecutive networks (e.g. one per training
            run): network j of block g is initialised from ``policy_generator(seeds[g], j)``. ``num_networks``
            must be a multiple of ``len(seeds)``.
        norm: ``"instance"`` or ``"none"`` (see the module doc).
        share_parameters: One network for all M members.
        members_per_network: Members per shared network (M must be a multiple); ignored if
            ``share_parameters``.
        member_networks: Instead of both, the network of each member (M ints; the networks ``0..K-1`` each
            used by at least one member). A mapping that is consecutive blocks of one size is the
            ``members_per_network`` policy (the same computation); any other (groups of different sizes or
            interleaved members) gives ``members_per_network = 0`` and evaluates each member's column with
            its network (:meth:`forward_groups`).
        in_layers, num_actions, view_width, view_depth: Input and output sizes (the paper: 7, 8, 10, 20; a
            trainer takes a game's from :func:`ctma.sims.protocol.game_shapes`). Observations may be packed
            (uint8 for up to 8 layers, int16 / int32 / int64 beyond) or unpacked (see the module doc).
        skip_empty_layers: Skip observation layers that are zero in the whole batch (exact; see the module
            doc).
        stable_norm: Normalise constant channels to exactly 0 (see the module doc).

    Raises:
        ValueError: For sizes the network cannot take (:func:`check_shapes`), in one line.
    """

    def __init__(
        self,
        num_members: int,
        *,
        seed: int = 0,
        seeds: Sequence[int] | None = None,
        norm: NormKind = "instance",
        share_parameters: bool = False,
        members_per_network: int = 1,
        in_layers: int = NUM_LAYERS,
        num_actions: int = NUM_ACTIONS,
        view_width: int = VIEW_WIDTH,
        view_depth: int = VIEW_DEPTH,
        skip_empty_layers: bool = True,
        stable_norm: bool = True,
        member_networks: Sequence[int] | None = None,
        _init: bool = True,
    ) -> None:
        super().__init__()
        _check_norm(norm)
        if num_members < 1:
            raise ValueError(f"num_members must be >= 1, got {num_members}")
        self._member_networks: Tensor | None = None
        if member_networks is not None:
            if share_parameters:
                raise ValueError("give share_parameters or member_networks, not both")
            members_per_network, self._member_networks = _network_map(member_networks, num_members)
        elif share_parameters:
            members_per_network = num_members
        if self._member_networks is None and (members_per_network < 1 or num_members % members_per_network):
            raise ValueError(
                f"members_per_network ({members_per_network}) must be >= 1 and divide "
                f"num_members ({num_members})"
            )
        self.num_members = num_members
        self.members_per_network = members_per_network
        self.num_networks = (
            num_members // members_per_network
            if self._member_networks is None
            else int(self._member_networks.max()) + 1
        )
        self.norm_kind: NormKind = norm
        self.in_layers = in_layers
        self.num_actions = num_actions
        self.view_width = view_width
        self.view_depth = view_depth
        self.skip_empty_layers = skip_empty_layers
        self.stable_norm = stable_norm
        self._shapes = parameter_shapes(norm, in_layers, num_actions, view_width, view_depth)
        self._convs = conv_layers(view_width, view_depth)
        self._names = {name: name.replace(".", "_") for name in self._shapes}
        for name, shape in self._shapes.items():
            self.register_parameter(self._names[name], nn.Parameter(torch.zeros(self.num_networks, *shape)))
        if _init:
            self.reset_parameters(seed=seed, seeds=seeds)

    # -----------------------------------------------------------------------------------------------
    # parameters
    def reset_parameters(self, seed: int = 0, seeds: Sequence[int] | None = None) -> None:
        """Re-initialise every network (see the class doc for how the seeds map to networks)."""
        if seeds is None:
            seeds = [seed]
        seeds = [int(s) for s in seeds]
        if not seeds or self.num_networks % len(seeds):
            raise ValueError(f"len(seeds) ({len(seeds)}) must divide num_networks ({self.num_networks})")
        per_block = self.num_networks // len(seeds)
        for k in range(self.num_networks):
            generator = policy_generator(seeds[k // per_block], k % per_block)
            self.load_network_state_dict(k, self._init_one(generator))

    def _init_one(self, generator: torch.Generator) -> dict[str, Tensor]:
        return init_parameters(
            generator, self.norm_kind, self.in_layers, self.num_actions, self.view_width, self.view_depth
        )

    def stacked(self, name: str) -> nn.Parameter:
        """The stacked parameter (num_networks, ...) of one ``PaperPolicy`` key, e.g. ``"conv1.weight"``."""
        return getattr(self, self._names[name])

    def stacked_parameters(self) -> Iterator[tuple[str, nn.Parameter]]:
        """(``PaperPolicy`` key, stacked parameter) pairs in a fixed order."""
        for name in self._shapes:
            yield name, self.stacked(name)

    def network_of(self, member: int) -> int:
        """Index of the network that member ``member`` uses."""
        if not 0 <= member < self.num_members:
            raise IndexError(f"member {member} out of range 0..{self.num_members - 1}")
        if self._member_networks is not None:
            return int(self._member_networks[member])
        return member // self.members_per_network

    @property
    def member_networks(self) -> Tensor | None:
        """int64 (M,): each member's network when they are not consecutive blocks of one size (see the class
        doc), else None (member m uses network ``m // members_per_network``)."""
        return self._member_networks

    def member_network_index(self) -> Tensor:
        """int64 (M,): the network of every member, whatever the mapping."""
        if self._member_networks is not None:
            return self._member_networks.clone()
        return torch.arange(self.num_members) // self.members_per_network

    def network_state_dict(self, network: int) -> dict[str, Tensor]:
        """Network ``network``'s parameters as a ``PaperPolicy`` state dict (detached copies)."""
        if not 0 <= network < self.num_networks:
            raise IndexError(f"network {network} out of range 0..{self.num_networks - 1}")
        return {name: p[network].detach().clone() for name, p in self.stacked_parameters()}

    def member_state_dict(self, member: int) -> dict[str, Tensor]:
        """The parameters member ``member`` acts with, as a ``PaperPolicy`` state dict."""
        return self.network_state_dict(self.network_of(member))

    def load_network_state_dict(self, network: int, state: Mapping[str, Tensor]) -> None:
        """Set network ``network``'s parameters from a ``PaperPolicy`` state dict.

        Raises:
            ValueError: If keys or shapes do not match this policy's networks.
        """
        if not 0 <= network < self.num_networks:
            raise IndexError(f"network {network} out of range 0..{self.num_networks - 1}")
        if set(state) != set(self._shapes):
            missing = sorted(set(self._shapes) - set(state))
            extra = sorted(set(state) - set(self._shapes))
            raise ValueError(f"network state keys do not match: missing {missing}, unexpected {extra}")
        with torch.no_grad():
            for name, p in self.stacked_parameters():
                value = torch.as_tensor(state[name])
                if tuple(value.shape) != self._shapes[name]:
                    raise ValueError(f"{name}: shape {tuple(value.shape)}, expected {self._shapes[name]}")
                p[network].copy_(value)

    def to_paper_policy(self, network: int) -> PaperPolicy:
        """A :class:`PaperPolicy` holding a copy of network ``network``."""
        policy = PaperPolicy(
            norm=self.norm_kind,
            in_layers=self.in_layers,
            num_actions=self.num_actions,
            view_width=self.view_width,
            view_depth=self.view_depth,
            generator=torch.Generator(),
            stable_norm=self.stable_norm,
        )
        policy.load_state_dict(self.network_state_dict(network))
        return policy

    def select_networks(
        self,
        networks: Sequence[int],
        members_per_network: int | None = None,
        member_networks: Sequence[int] | None = None,
    ) -> BatchedTeamPolicy:
        """A new policy holding copies of ``networks`` (e.g. one training run's agents), in that order.

        Its members are ``members_per_network`` per network (default this policy's), or mapped to the new
        networks ``0..len(networks)-1`` by ``member_networks`` (needed when this policy's mapping is not
        consecutive blocks of one size).
        """
        per = self.members_per_network if members_per_network is None else members_per_network
        if member_networks is None and per < 1:
            raise ValueError(
                "this policy maps members to networks freely (member_networks): select networks with "
                "member_networks or members_per_network"
            )
        policy = BatchedTeamPolicy(
            len(networks) * per if member_networks is None else len(member_networks),
            norm=self.norm_kind,
            members_per_network=max(per, 1),
            member_networks=member_networks,
            in_layers=self.in_layers,
            num_actions=self.num_actions,
            view_width=self.view_width,
            view_depth=self.view_depth,
            skip_empty_layers=self.skip_empty_layers,
            stable_norm=self.stable_norm,
            _init=False,
        )
        for new, old in enumerate(networks):
            policy.load_network_state_dict(new, self.network_state_dict(old))
        return policy.to(self.device)

    @property
    def device(self) -> torch.device:
        """The device the parameters live on."""
        return self.stacked("head.weight").device

    @classmethod
    def from_network_states(
        cls, states: Sequence[Mapping[str, Tensor]], members_per_network: int = 1, **kwargs: object
    ) -> BatchedTeamPolicy:
        """A policy whose networks are the given ``PaperPolicy`` state dicts (norm, ``in_layers`` and
        ``num_actions`` are inferred from them unless given; the view must be given unless it is the paper's)."""
        if not states:
            raise ValueError("states must hold at least one network")
        norm = "instance" if "norm1.weight" in states[0] else "none"
        first = states[0]
        if "conv1.weight" in first and "head.weight" in first:  # else the key check below names what is missing
            kwargs.setdefault("in_layers", int(torch.as_tensor(first["conv1.weight"]).shape[1]))
            kwargs.setdefault("num_actions", int(torch.as_tensor(first["head.weight"]).shape[0]))
        policy = cls(
            len(states) * members_per_network,
            norm=norm,
            members_per_network=members_per_network,
            _init=False,
            **kwargs,
        )  # type: ignore[arg-type]
        for k, state in enumerate(states):
            policy.load_network_state_dict(k, state)
        return policy

    # -------------------------------------------------------------------------------------------------
    # forward
    def forward(self, obs: Tensor) -> Tensor:
        """Logits (M, B, A) of observations (M, B, L, W, D) unpacked or (M, B, W, D) packed (see the module
        doc)."""
        return self.forward_batch_major(obs.transpose(0, 1)).transpose(0, 1)

    def log_probs(self, obs: Tensor, temperature: float | Tensor = 1.0) -> Tensor:
        """Log-probabilities (M, B, A) of the softmax of logits / temperature (a scalar or one per member)."""
        logits = self(obs)
        return torch.log_softmax(logits / _member_column(temperature, logits, member_dim=0), dim=-1)

    def forward_batch_major(self, obs: Tensor) -> Tensor:
        """Logits (B, M, A) of batch-major observations (B, M, L, W, D) unpacked or (B, M, W, D) packed.

        This is the layout the engine produces (envs first), so rollouts and updates avoid a transpose.
        """
        obs = observations_tensor(obs)
        packed = self._check_observations(obs, "M")
        batch, members = obs.shape[:2]
        if members != self.num_members:
            raise ValueError(f"observations have {members} members, the policy has {self.num_members}")
        spatial = tuple(obs.shape[-2:])
        if spatial != (self.view_width, self.view_depth):
            raise ValueError(
                f"observation view {spatial}, the policy expects {(self.view_width, self.view_depth)}"
            )
        if self._member_networks is not None:  # a free mapping: each member's column with its network
            return self._grouped_forward(obs, packed, self._member_networks.to(obs.device))
        k, p = self.num_networks, self.members_per_network
        if p > 1:  # members of one network become extra samples: (B, K, p, ...) -> (B * p, K, ...)
            obs = (
                obs.reshape(batch, k, p, *obs.shape[2:]).transpose(1, 2).reshape(batch * p, k, *obs.shape[2:])
            )
        logits = self._grouped_forward(obs, packed)  # (B * p, K, A)
        if p > 1:
            logits = logits.reshape(batch, p, k, -1).transpose(1, 2).reshape(batch, members, -1)
        return logits

    def forward_groups(self, obs: Tensor, networks: Tensor) -> Tensor:
        """Logits (B, G, A) of observations (B, G, L, W, D) unpacked or (B, G, W, D) packed, where column g
        is evaluated by network ``networks[g]``.

        A network may evaluate several columns (its samples spread over them) or none: this is how an update
        batches networks that have different numbers of samples (see
        :func:`ctma.learn.reinforce.pack_samples`). Gradients flow back into the stacked parameters (the
        columns of one network add up).

        Args:
            obs: The observations, ``B`` samples in each of ``G`` columns.
            networks: int64 (G,), the network index of each column.
        """
        obs = observations_tensor(obs)
        packed = self._check_observations(obs, "G")
        networks = torch.as_tensor(networks, dtype=torch.int64)
        if networks.dim() != 1 or len(networks) != obs.shape[1]:
            raise ValueError(f"networks must be (G,) = ({obs.shape[1]},), got {tuple(networks.shape)}")
        if len(networks) and not 0 <= int(networks.min()) <= int(networks.max()) < self.num_networks:
            raise ValueError(f"network indices must be in 0..{self.num_networks - 1}")
        return self._grouped_forward(obs, packed, networks)

    def _check_observations(self, obs: Tensor, column: str) -> bool:
        """Whether ``obs`` is packed; a one-line ``ValueError`` unless it is a form this policy reads."""
        layers = self.in_layers
        expected = (
            f"observations must be (B, {column}, {layers}, W, D) unpacked or (B, {column}, W, D) packed "
            f"({'uint8, ' if layers <= 8 else ''}int16, int32 or int64 holding bit k = layer k)"
        )
        if obs.dim() == 4:
            capacity = packed_capacity(obs.dtype)
            if capacity is None:
                raise ValueError(f"{expected}, got {tuple(obs.shape)} {obs.dtype}")
            if capacity < layers:
                raise ValueError(
                    f"packed {obs.dtype} observations hold {capacity} layers, the policy takes {layers}: pack "
                    "them into a wider integer (int16, int32, int64) or pass them unpacked"
                )
            return True
        if obs.dim() != 5:
            raise ValueError(f"{expected}, got {tuple(obs.shape)} {obs.dtype}")
        if obs.shape[2] != layers:
            raise ValueError(f"observations have {obs.shape[2]} layers, the policy takes {layers}")
        return False

    def _grouped_forward(self, obs: Tensor, packed: bool, networks: Tensor | None = None) -> Tensor:
        n, k = obs.shape[:2]
        w, d = self.view_width, self.view_depth
        if self.skip_empty_layers and obs.device.type == "cpu":
            # Off the CPU the check would cost a device sync; skipped layers contribute exact zeros anyway.
            layers = tuple(active_layers(obs, packed, self.in_layers))
        else:
            layers = tuple(range(self.in_layers))
        c = len(layers)
        weights = self._weights(layers, networks)
        dtype = self.stacked("head.weight").dtype
        # Unpack to channels-last (N, W, D, K, C) float, seen as a (N, K*C, W, D) channels-last tensor.
        if packed:
            x = obs.permute(0, 2, 3, 1).contiguous().unsqueeze(-1)
            shifts = weights["shifts"]
            if shifts is None or obs.dtype != torch.uint8:  # a wider packing shifts in its own dtype
                shifts = torch.tensor(layers, dtype=obs.dtype, device=obs.device)
            x = ((x >> shifts) & 1).to(dtype)
        else:
            x = obs if c == self.in_layers else obs[:, :, list(layers)]
            x = x.to(dtype).permute(0, 3, 4, 1, 2).contiguous()
        x = x.view(n, w, d, k * c).permute(0, 3, 1, 2)
        conv1 = self._convs[0]
        h = F.conv2d(
            x, weights["conv1.weight"], weights["conv1.bias"], conv1.stride, conv1.padding, groups=k
        )
        h = self._norm_relu(h.contiguous(), weights, 1, shift=False)
        for i, layer in enumerate(self._convs[1:], 2):
            h = F.conv2d(
                h,
                weights[f"{layer.name}.weight"],
                weights[f"{layer.name}.bias"],
                stride=layer.stride,
                padding=layer.padding,
                groups=k,
            )
            h = self._norm_relu(h, weights, i, shift=layer.padding == (0, 0))
        features = h.reshape(n, k, -1).transpose(0, 1)  # (K, N, F)
        logits = torch.baddbmm(weights["head.bias"], features, weights["head.weight"])  # (K, N, A)
        return logits.transpose(0, 1)

    def _weights(self, layers: tuple[int, ...], networks: Tensor | None = None) -> dict[str, Tensor | None]:
        """The stacked parameters in the shapes the grouped ops take (of the networks ``networks``, one per
        group, if given); cached while no gradient is needed (a rollout's many small forwards), keyed by the
        parameters' versions so any update invalidates it."""
        params = [p for _, p in self.stacked_parameters()]
        cacheable = networks is None and not (
            torch.is_grad_enabled() and any(p.requires_grad for p in params)
        )
        if cacheable:
            key = (layers, tuple((p._version, p.data_ptr()) for p in params))
            cached = getattr(self, "_weights_cache", None)
            if cached is not None and cached[0] == key:
                return cached[1]

        def stacked(name: str) -> Tensor:
            p = self.stacked(name)
            return p if networks is None else p.index_select(0, networks)

        k, c = self.num_networks if networks is None else len(networks), len(layers)
        w1 = stacked("conv1.weight")
        if c != self.in_layers:
            w1 = w1[:, :, list(layers)]
        # With stable_norm the norms cancel the conv biases exactly; they are not applied (see the module
        # doc).
        conv_bias = not (self.norm_kind == "instance" and self.stable_norm)
        weights: dict[str, Tensor | None] = {
            # The uint8 path's shifts (a wider packing makes its own, in its dtype: see _grouped_forward).
            "shifts": _SHIFTS[list(layers)].to(w1.device) if max(layers) < 8 else None,
            "conv1.weight": w1.reshape(k * HIDDEN, c, 3, 3),
            "head.weight": stacked("head.weight").transpose(1, 2),
            "head.bias": stacked("head.bias").unsqueeze(1),
        }
        for name, kernel in _KERNELS:
            if name != "conv1":
                weights[f"{name}.weight"] = stacked(f"{name}.weight").reshape(
                    k * HIDDEN, HIDDEN, kernel, kernel
                )
            weights[f"{name}.bias"] = stacked(f"{name}.bias").reshape(-1) if conv_bias else None
        if self.norm_kind == "instance":
            for i in (1, 2, 3):
                weights[f"norm{i}.weight"] = stacked(f"norm{i}.weight").reshape(-1)
                weights[f"norm{i}.bias"] = stacked(f"norm{i}.bias").reshape(-1)
        if cacheable:
            if not torch.is_grad_enabled():
                weights = {name: None if t is None else t.contiguous() for name, t in weights.items()}
            self._weights_cache = (key, weights)
        return weights

    def _norm_relu(self, h: Tensor, weights: dict[str, Tensor | None], index: int, shift: bool) -> Tensor:
        if self.norm_kind == "instance":
            if self.stable_norm and shift:  # after an unpadded conv (see "Constant channels")
                h = h - h[:, :, :1, :1]
            h = F.group_norm(
                h, h.shape[1], weights[f"norm{index}.weight"], weights[f"norm{index}.bias"], NORM_EPS
            )
        return torch.relu_(h)  # in place: neither group_norm nor conv2d needs its output for the backward

    def extra_repr(self) -> str:
        return (
            f"num_members={self.num_members}, num_networks={self.num_networks}, "
            f"members_per_network={self.members_per_network}, norm={self.norm_kind!r}, "
            f"stable_norm={self.stable_norm}"
        )


def _network_map(member_networks: Sequence[int], num_members: int) -> tuple[int, Tensor | None]:
    """``(members_per_network, None)`` for a mapping that is consecutive blocks of one size (the block policy),
    else ``(0, the mapping as int64 (M,))``.

    Raises:
        ValueError: In one line, for a mapping of the wrong length, negative entries or an unused network.
    """
    index = torch.as_tensor([int(k) for k in member_networks], dtype=torch.int64)
    if index.dim() != 1 or len(index) != num_members:
        raise ValueError(f"member_networks must hold one network per member ({num_members}), got {len(index)}")
    if int(index.min()) < 0:
        raise ValueError(f"member_networks must be network indices >= 0, got {index.tolist()}")
    counts = torch.bincount(index)
    if bool((counts == 0).any()):
        unused = (counts == 0).nonzero().squeeze(1).tolist()
        raise ValueError(f"member_networks must use every network 0..{len(counts) - 1}; unused: {unused}")
    per = num_members // len(counts)
    if bool((counts == per).all()) and torch.equal(index, torch.arange(num_members) // per):
        return per, None
    return 0, index


def _member_column(temperature: float | Tensor, logits: Tensor, member_dim: int) -> float | Tensor:
    """A temperature broadcastable against ``logits`` (a scalar, or one value per member along
    ``member_dim``)."""
    if isinstance(temperature, Tensor) and temperature.dim() > 0:
        shape = [1] * logits.dim()
        shape[member_dim] = -1
        return temperature.to(logits.dtype).reshape(shape)
    return float(temperature)
