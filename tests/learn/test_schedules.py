"""Temperature schedules against the values listed in docs/crossing.md ("How the original evaluated")."""

from __future__ import annotations

import pytest

from ctma.learn.schedules import TemperatureSchedule, checkpoint_temperature, temperature

CHECKPOINTS = (500, 1000, 1500, 2000, 2500, 3000)
# docs/crossing.md, "How the original evaluated": the temperature stored with (and used to evaluate) each
# checkpoint, as printed.
SPEC_VALUES = {
    2.0: ("1.8337", "1.6670", "1.5003", "1.3337", "1.1670", "1.00033"),
    1.5: ("1.4168", "1.3335", "1.2502", "1.1668", "1.0835", "1.00017"),
    8.0: ("6.8357", "5.669", "4.5023", "3.3357", "2.169", "1.0023"),
}


@pytest.mark.parametrize("t0", sorted(SPEC_VALUES))
def test_checkpoint_temperatures_match_the_spec(t0: float) -> None:
    for checkpoint, printed in zip(CHECKPOINTS, SPEC_VALUES[t0], strict=True):
        decimals = len(printed.split(".")[1])
        value = checkpoint_temperature(t0, 3000, checkpoint)
        assert f"{value:.{decimals}f}" == printed, (t0, checkpoint, value)


def test_other_spec_values() -> None:
    assert f"{checkpoint_temperature(1.25, 3000, 500):.4f}" == "1.2084"
    assert f"{checkpoint_temperature(1.25, 3000, 3000):.5f}" == "1.00008"
    assert f"{checkpoint_temperature(4.0, 3000, 500):.3f}" == "3.501"
    assert f"{checkpoint_temperature(4.0, 3000, 3000):.3f}" == "1.001"
    assert all(checkpoint_temperature(1.0, 3000, c) == 1.0 for c in CHECKPOINTS)


def test_schedule_formula() -> None:
    assert temperature(0, 2.0, 3000) == 2.0
    assert round(temperature(500, 2.0, 3000), 4) == 1.8333
    assert f"{temperature(499, 2.0, 3000):.4f}" == "1.8337"
    assert temperature(2999, 2.0, 3000) == pytest.approx(1 + 1 / 3000)
    assert temperature(3000, 2.0, 3000) == 1.0
    assert temperature(10_000, 2.0, 3000) == 1.0  # never below 1
    schedule = TemperatureSchedule(8.0, 3000)
    assert schedule(499) == checkpoint_temperature(8.0, 3000, 500) == schedule.at_checkpoint(500)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: temperature(-1, 2.0, 3000), "episode"),
        (lambda: temperature(0, 0.5, 3000), "t0"),
        (lambda: temperature(0, float("nan"), 3000), "t0"),
        (lambda: temperature(0, 2.0, 0), "episodes"),
        (lambda: checkpoint_temperature(2.0, 3000, 0), "checkpoint"),
        (lambda: TemperatureSchedule(2.0, -5), "episodes"),
    ],
)
def test_bad_arguments(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()
