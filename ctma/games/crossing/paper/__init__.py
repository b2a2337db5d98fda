"""The paper's experiments on the Crossing: its training presets (Tables 3-5), its printed numbers, the grids of
presets x seeds that reproduce them, their results as data and the tables and plots beside the paper.

* :mod:`ctma.games.crossing.paper.presets` — the named presets (``ctma presets``, ``ctma train preset:NAME``);
* :mod:`ctma.games.crossing.paper.numbers` — the numbers the paper prints;
* :mod:`ctma.games.crossing.paper.reproduce` — the grids behind ``ctma reproduce``;
* :mod:`ctma.games.crossing.paper.results`, :mod:`~ctma.games.crossing.paper.tables`,
  :mod:`~ctma.games.crossing.paper.placement` — a grid's results, its tables and plots, a printed point's rank.

The game-free part, running a grid's groups on local processes or Ray, is the core's :mod:`ctma.experiments.backends`.
"""
