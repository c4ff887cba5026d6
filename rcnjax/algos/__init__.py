"""The algorithms the training loop (`rcnjax.loop`) runs, by the name a config gives (`algo=`)."""

from __future__ import annotations

from rcnjax.algos.es import ES

ALGORITHMS = {"es": ES}


def make_algorithm(config, model, shares: int):
    """The algorithm of `config` for `model`, its population split into `shares`."""
    return ALGORITHMS["es"](config, model, shares)
