"""The paper's printed numbers, as data (checkpoints 500, 1000, ..., 3000).

Source: the paper's Tables 5 (baseline) and 8 (static-zone followers, T0 = 2.0), which the original
implementation's evaluation notebooks print exactly (docs/crossing.md, "What the original printed"). Table 9
(trajectory-trained followers on food_d37) and the T0 = 1.5 static rows were never printed in the original's
stored notebooks, so only the paper's aggregate values for them exist (Tables 6 and 7).
"""

from __future__ import annotations

CHECKPOINTS = (500, 1000, 1500, 2000, 2500, 3000)

# Table 5: preset name -> (apples per agent, agents crossed) per checkpoint.
BASELINE: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "baseline_t1.0_300": ((27.47, 35.36, 36.11, 35.97, 31.38, 35.46), (6.27, 6.0, 5.1, 4.8, 4.93, 4.27)),
    "baseline_t1.0_600": ((29.68, 34.10, 33.26, 35.26, 35.30, 37.16), (3.5, 3.43, 4.93, 5.03, 4.77, 5.2)),
    "baseline_t1.25_300": ((24.61, 34.12, 35.59, 35.21, 34.32, 35.50), (3.73, 5.1, 5.27, 4.53, 3.37, 3.43)),
    "baseline_t1.25_600": ((31.22, 34.95, 35.63, 37.08, 36.84, 27.25), (3.63, 4.9, 5.57, 4.07, 3.5, 1.13)),
    "baseline_t1.5_300": ((17.97, 34.2, 36.53, 36.47, 33.72, 37.50), (4.47, 4.7, 5.07, 5.6, 2.73, 4.47)),
    "baseline_t1.5_600": ((29.53, 32.99, 33.06, 34.93, 35.63, 9.3), (2.33, 2.6, 1.03, 1.2, 1.0, 0.0)),
    "baseline_t1.5_1200": ((27.71, 29.96, 31.05, 34.66, 35.54, 32.90), (1.93, 2.03, 1.83, 2.93, 2.7, 1.1)),
    "baseline_t2.0_300": ((19.62, 27.74, 34.39, 35.93, 35.22, 36.79), (2.8, 3.6, 3.53, 4.1, 3.2, 3.43)),
    "baseline_t2.0_600": ((26.19, 32.69, 36.09, 37.28, 36.39, 35.58), (3.4, 3.13, 3.0, 2.77, 2.0, 2.0)),
    "baseline_t2.0_1200": ((32.13, 37.09, 38.83, 35.35, 14.14, 35.92), (3.97, 3.57, 3.13, 1.33, 0.47, 1.0)),
    "baseline_t4.0_300": ((7.28, 31.14, 35.54, 37.24, 33.79, 30.80), (1.13, 3.63, 4.0, 3.6, 2.7, 1.83)),
    "baseline_t4.0_600": ((10.12, 30.24, 32.1, 36.82, 33.58, 18.86), (1.2, 2.87, 2.43, 1.93, 1.77, 0.57)),
    "baseline_t4.0_1200": ((8.99, 15.52, 13.96, 25.39, 10.66, 9.23), (0.1, 0.53, 0.4, 2.07, 0.13, 0.17)),
    "baseline_t8.0_300": ((1.31, 15.23, 30.32, 32.98, 32.35, 29.31), (0.03, 1.27, 2.73, 3.5, 3.23, 2.73)),
    "baseline_t8.0_600": ((5.72, 29.64, 34.96, 33.28, 23.85, 9.3), (0.3, 2.93, 3.1, 1.7, 1.1, 0.0)),
    "baseline_t8.0_1200": ((7.65, 25.23, 30.9, 35.36, 30.90, 13.71), (0.37, 1.17, 1.13, 1.9, 1.27, 0.17)),
}

# Training curves printed by the original (running mean of crossed, EMA 0.99, every 200 episodes).
TRAINING_CURVES: dict[str, tuple[float, ...]] = {
    "baseline_t1.0_300": (0.52, 2.80, 4.39, 5.27, 4.96, 5.14, 4.84, 4.67, 4.80, 5.00, 4.20, 4.32, 5.12, 5.03, 4.78),
}

# Every printed point, as episode -> crossed EMA (docs/crossing.md, "What the original printed": some curves
# were printed only in part, e.g. the first six points and the last one).
PRINTED_CURVES: dict[str, dict[int, float]] = {
    "baseline_t1.0_300": {200 * (i + 1): v for i, v in enumerate(TRAINING_CURVES["baseline_t1.0_300"])},
    "baseline_t1.0_600": {3000: 5.23},
    "baseline_t1.25_300": {200: 0.09, 400: 1.51, 600: 2.96, 800: 3.84, 1000: 4.18, 1200: 5.43, 3000: 3.08},
    "baseline_t1.25_600": {200: 1.37, 400: 3.99, 600: 3.92, 800: 4.37, 1000: 4.99, 1200: 5.30, 3000: 2.05},
    "traj_T7_t2.0": {200: 0.42, 400: 4.95, 600: 7.20, 800: 8.36, 1000: 8.90, 1200: 9.40,
                     2600: 9.15, 2800: 9.14, 3000: 8.15},
    "traj_T8_t2.0": {200: 0.36, 400: 4.13, 600: 7.56, 800: 8.56, 1000: 8.73, 1200: 7.91, 3000: 8.40},
    "traj_T7_t1.5": {200: 0.66, 400: 5.89, 600: 8.08, 800: 8.60, 1000: 8.72, 1200: 9.07, 3000: 8.80},
    "traj_T8_t1.5": {200: 1.12, 400: 6.21, 600: 8.21, 800: 8.76, 1000: 9.44, 1200: 9.41, 3000: 9.59},
}

# The paper's aggregate rows: means over the 8 evaluation trajectories x 2 training settings, per checkpoint.
TABLE6_STATIC: dict[float, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # T0 -> (crossed, apples per agent); followers trained on static zones (20, 1) and (20, 2).
    2.0: ((6.2, 7.4, 7.5, 7.0, 6.9, 6.2), (17.8, 18.8, 19.5, 17.1, 17.1, 17.7)),
    1.5: ((7.6, 7.9, 7.1, 7.2, 6.8, 6.1), (20.9, 19.6, 17.1, 16.8, 15.6, 13.9)),
}
TABLE7_TRAJECTORY: dict[float, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # T0 -> (crossed, apples per agent); followers trained on trajectories T7 and T8.
    2.0: ((8.0, 9.2, 8.8, 9.1, 8.7, 8.2), (23.1, 21.8, 20.7, 21.4, 19.7, 16.3)),
    1.5: ((8.9, 8.9, 8.8, 8.6, 8.1, 8.9), (22.3, 22.3, 18.9, 19.0, 17.6, 20.3)),
}

# The original's printed training times, for the speed comparison (docs/crossing.md, "What the original
# printed").
ORIGINAL_TRAINING_MINUTES = {"baseline_t1.0_300": 168.52, "traj_T8_t1.5": 338.27, "traj_T8_t2.0": 309.50}
