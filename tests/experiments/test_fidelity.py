"""examples/fidelity: the original's per-agent training maths as the differential's oracle, and its summary.

The oracle must be the original's maths and nothing else: its networks are laid out and initialised like the
original's, one update equals ctma's per-agent reference loop with plain norms (PaperLoopTrainer,
stable_norm=false) except in the conv biases in front of a norm (their true gradient is 0; the computed one is
rounding noise whose sign depends on the kernel, so Adam moves them by about lr either way), and the summary's
intervals behave as the protocol says.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ctma.learn.networks import PaperPolicy, parameter_shapes
from ctma.learn.trainer import PaperLoopTrainer

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples" / "fidelity"))

from original_maths import OriginalMathsTrainer, OriginalPolicy  # noqa: E402
from summarize import crossed_ema, difference_ci, seed_summary  # noqa: E402

CONV_BIASES = {"conv1.bias", "conv2.bias", "conv3.bias"}


def test_the_original_layout_draws_the_same_network_as_paper_policy() -> None:
    obs = (torch.rand(2, 7, 10, 20, generator=torch.Generator().manual_seed(1)) < 0.1).float()
    for network in (0, 7):
        original = OriginalPolicy(3, network)
        reference = PaperPolicy(3, network, stable_norm=False)
        expected = torch.softmax(reference(obs), dim=-1)
        for i in range(len(obs)):  # the original always forwarded one observation (train-mode BatchNorm)
            assert torch.allclose(original(obs[i : i + 1], 1.0), expected[i : i + 1], atol=1e-6)
        assert float(original.parameter("norm2.weight").detach().min()) >= 0.0  # PyTorch 0.4's U(0, 1) scale


def test_one_update_of_the_original_maths_is_ctmas_reference_loop_with_plain_norms() -> None:
    steps, lr = 60, 1e-3
    original = OriginalMathsTrainer(5, steps=steps, lr=lr)
    row = original.train_episode()
    reference = PaperLoopTrainer(
        5, {"stable_norm": False, "lr": lr}, env={"rules": "paper"}, steps=steps, culture="pacifist"
    )
    metrics = reference.train_episode()
    assert row["crossed"] == metrics["crossed"] and row["apples_per_agent"] == metrics["apples_per_agent"]
    assert row["grad_norm"] == pytest.approx(float(np.mean(metrics["grad_norm"])), rel=1e-4)
    for name in parameter_shapes():
        ours = torch.stack([p.parameter(name).detach() for p in original.policies])
        theirs = torch.stack([dict(p.named_parameters())[name].detach() for p in reference.policies])
        gap = float((ours - theirs).abs().max())
        assert gap <= (2 * lr + 1e-6 if name in CONV_BIASES else 1e-6), name


def test_the_original_log_probability_is_the_log_of_clamped_probabilities() -> None:
    """Categorical(probs) clamps to [eps, 1 - eps]: a near-certain action's log-prob has no gradient, where
    log_softmax's is (1 - p) -- at most float32's eps per step, so the clamp cannot move a run."""
    logits = torch.tensor([30.0, 0.0, 0.0], requires_grad=True)
    probs = torch.softmax(logits, dim=-1)
    log_prob = torch.distributions.Categorical(probs).log_prob(torch.tensor(0))
    log_prob.backward()
    eps = torch.finfo(torch.float32).eps
    assert float(log_prob.detach()) == pytest.approx(float(np.log1p(-eps)))
    assert logits.grad is not None and float(logits.grad.abs().max()) == 0.0
    exact = torch.autograd.grad(torch.log_softmax(logits, dim=-1)[0], logits)[0]
    assert 0.0 < float(exact.abs().max()) <= eps


def test_crossed_ema_starts_at_the_first_episode_and_decays_by_0_99() -> None:
    ema = crossed_ema([2.0, 0.0, 10.0])
    assert ema[0] == 2.0 and ema[1] == pytest.approx(1.98) and ema[2] == pytest.approx(0.99 * 1.98 + 0.1)
    rows = [{"episode": float(i), "crossed": float(i >= 3), "apples_per_agent": 1.0} for i in range(200)]
    summary = seed_summary(rows)
    assert summary["first_crossing_episode"] == 4 and summary["crossed_ema"]["200"] == pytest.approx(
        float(crossed_ema([r["crossed"] for r in rows])[-1])
    )


def test_difference_interval_excludes_zero_only_for_separated_seeds() -> None:
    high, low = [5.0, 5.1, 4.9, 5.05, 4.95], [3.0, 3.1, 2.9, 3.05, 2.95]
    apart = difference_ci(high, low)
    assert apart["low"] > 0 and apart["low"] <= 2.0 <= apart["high"]
    overlapping = difference_ci([1.0, 3.0, 2.0, 4.0, 0.0], [2.0, 1.0, 3.0, 0.5, 3.5])
    assert overlapping["low"] < 0 < overlapping["high"]


FIRST_UPDATES = Path(__file__).resolve().parents[2] / "docs" / "results" / "fidelity" / "first_updates.json"
REPRODUCING = Path(__file__).resolve().parents[2] / "docs" / "reproducing.md"


def _window(data: dict, side: str, window: str, key: str) -> float:
    values = [s["windows"][window][key] for s in data["sides"][side].values()]
    return float(np.mean(values))


def test_the_published_first_update_statements_hold_for_the_committed_results() -> None:
    """docs/reproducing.md, "The candidates, one by one": what its words say of the first updates."""
    import json

    data = json.loads(FIRST_UPDATES.read_text())
    assert all(len(data["sides"][s]) >= 5 for s in ("original", "ctma", "ctma_plain_norm"))
    exact = _window(data, "ctma", "0-1", "grad_norm")
    for noisy in ("original", "ctma_plain_norm"):  # "far larger there than with stable_norm"
        assert _window(data, noisy, "0-1", "grad_norm") > 10 * exact
        assert _window(data, noisy, "0-1", "clipped") > 0.0  # "the clip acts on some agents' first update"
    assert _window(data, "ctma", "0-1", "clipped") == 0.0
    # "the norm1 shift's Adam second moment stays several times larger" (than with stable_norm) ...
    original_v = _window(data, "original", "1-10", "adam_v.norm1.bias")
    assert _window(data, "ctma", "1-10", "adam_v.norm1.bias") < 0.5 * original_v
    assert 0.5 < _window(data, "ctma_plain_norm", "1-10", "adam_v.norm1.bias") / original_v < 2.0
    # ... "the gradient norms of updates 2-10 agree across the sides"
    later = [_window(data, s, "1-10", "grad_norm") for s in ("original", "ctma", "ctma_plain_norm")]
    assert max(later) < 1.5 * min(later)


def test_the_published_first_updates_block_is_what_the_results_file_gives() -> None:
    from report import first_updates_block

    text = REPRODUCING.read_text()
    begin, end = "<!-- begin generated: fidelity-first-updates -->\n", "<!-- end generated: fidelity-first-updates -->"
    assert begin in text and end in text
    assert text.split(begin, 1)[1].split(end, 1)[0].strip() == first_updates_block().strip()


def test_the_published_differential_block_is_what_the_results_file_gives() -> None:
    from report import differential_block

    text = REPRODUCING.read_text()
    begin, end = "<!-- begin generated: fidelity-differential -->\n", "<!-- end generated: fidelity-differential -->"
    assert text.split(begin, 1)[1].split(end, 1)[0].strip() == differential_block().strip()


def test_sides_are_compared_on_the_episodes_every_seed_has_reached() -> None:
    from summarize import summarize

    def rows(n: int, crossed: float) -> list[dict[str, float]]:
        return [{"episode": float(i), "crossed": crossed, "apples_per_agent": crossed} for i in range(n)]

    data = summarize(
        {"ctma": {1: rows(300, 1.0), 2: rows(300, 1.0)}, "ctma_plain_norm": {1: rows(250, 2.0), 2: rows(260, 2.0)}}
    )
    assert {s["episodes"] for side in data["sides"].values() for s in side.values()} == {250}
    assert data["comparisons"]["ctma_plain_norm - ctma"]["apples_last_100"]["difference"] == pytest.approx(1.0)
    assert "crossed_ema/200" in data["comparisons"]["ctma_plain_norm - ctma"]


def _constant_rows(crossed: float, apples: float, n: int = 1000) -> list[dict[str, float]]:
    return [{"episode": float(i), "crossed": crossed, "apples_per_agent": apples} for i in range(n)]


def _runs(original: dict[int, tuple[float, float]]) -> dict[str, dict[int, list[dict[str, float]]]]:
    """ctma and ctma_plain_norm at 5 seeds spread around 3 crossers / 17 apples, and the given original_code
    seeds ({seed: (crossed, apples)})."""
    spread = {100: (2.6, 16.5), 101: (3.4, 17.5), 102: (3.0, 17.0), 103: (2.8, 16.8), 104: (3.2, 17.2)}
    return {
        "ctma": {s: _constant_rows(c, a) for s, (c, a) in spread.items()},
        "ctma_plain_norm": {s: _constant_rows(c + 0.1, a) for s, (c, a) in spread.items()},
        "original_code": {s: _constant_rows(c, a) for s, (c, a) in original.items()},
    }


def test_the_original_code_side_is_compared_with_both_ctma_sides_in_crossed_and_apples() -> None:
    from summarize import summarize

    data = summarize(_runs({100: (5.0, 18.0), 101: (5.0, 18.0)}))
    for other in ("ctma", "ctma_plain_norm"):
        pair = data["comparisons"][f"original_code - {other}"]
        for c in ("600", "800", "1000"):
            assert pair[f"crossed_ema/{c}"]["n_a"] == 2 and pair[f"crossed_ema/{c}"]["n_b"] == 5
            assert pair[f"apples_100/{c}"]["difference"] == pytest.approx(1.0)  # 18 against a mean of 17
    assert data["comparisons"]["original_code - ctma"]["crossed_ema/1000"]["difference"] == pytest.approx(2.0)
    assert data["sides"]["original_code"]["100"]["apples_100"]["600"] == pytest.approx(18.0)


def test_the_original_code_verdict_says_plainly_when_it_has_too_few_seeds_or_none() -> None:
    from report import original_code_verdicts
    from summarize import summarize

    none = summarize({k: v for k, v in _runs({}).items() if k != "original_code"})
    assert original_code_verdicts(none) == [
        "The original's own code: no seed has finished its episodes yet (0 of the 5 the criterion needs), so "
        "there is no comparison with it yet."
    ]
    one = original_code_verdicts(summarize(_runs({100: (3.0, 17.0)})))
    assert all("only 1 seed of the original's code" in v and "no verdict yet" in v for v in one)
    two = original_code_verdicts(summarize(_runs({100: (3.1, 17.0), 101: (2.9, 17.1)})))
    assert all("only 2 seeds" in v and "fewer than the 5 per side" in v and "holds at these seeds" in v for v in two)


def test_the_original_code_verdict_applies_the_criterion_at_five_seeds() -> None:
    from report import original_code_verdicts
    from summarize import summarize

    same = {100: (2.7, 16.6), 101: (3.3, 17.4), 102: (3.0, 17.0), 103: (2.9, 16.9), 104: (3.1, 17.1)}
    held = original_code_verdicts(summarize(_runs(same)))
    assert all("indistinguishable at 600, 800 and 1000 episodes, in crossed and in apples" in v for v in held)
    higher = {s: (c + 1.5, a) for s, (c, a) in same.items()}  # 1.5 crossers more, apples the same
    failed = original_code_verdicts(summarize(_runs(higher)))
    assert all(
        "not shown indistinguishable (fails: crossed at 600, crossed at 800, crossed at 1000)" in v for v in failed
    )


def test_seeds_kept_from_an_earlier_results_file_compare_as_their_rows_did() -> None:
    import json

    from summarize import kept_seeds, summarize

    runs = _runs({100: (5.0, 18.0), 101: (4.0, 17.0)})
    whole = summarize(runs)
    previous = json.loads(json.dumps(whole))  # as committed: a JSON file
    only_new = {"original_code": {101: runs["original_code"][101]}}  # the other rows are gone with their machine
    kept = kept_seeds(previous, only_new)
    assert sorted(kept) == ["ctma", "ctma_plain_norm", "original_code"] and sorted(kept["original_code"]) == [100]
    assert json.loads(json.dumps(summarize(only_new, kept))) == previous
    short = {"original_code": {102: _constant_rows(4.0, 17.0, n=900)}}
    with pytest.raises(ValueError, match=r"^kept seeds .*ctma seed 100 \(1000\).* than the rows' 900: give their"):
        summarize(short, kept_seeds(previous, short))
