"""Experiments: the paper's presets and printed numbers, grids of presets x seeds, their results and tables
(training runs themselves are :mod:`ctma.training`)."""
