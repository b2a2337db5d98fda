"""Grids of training runs: :mod:`ctma.experiments.backends` runs a grid's groups in this process, a local process
pool or as Ray tasks (it knows no game).

The paper's presets, printed numbers, grids, results and tables are the Crossing's
(:mod:`ctma.games.crossing.paper`); their old paths here (``ctma.experiments.paper``, ``.paper_numbers``,
``.reproduce``, ``.results``, ``.tables``, ``.placement``) stay importable as the same module objects.
"""
