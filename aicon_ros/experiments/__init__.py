"""Experiments outside the core: the scenario suite (`scenarios`), run by `aicon-experiment`."""
