"""Experiments: training configs, the training loop with run directories, the paper's presets and reports."""
