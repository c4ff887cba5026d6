"""The algorithms the training loop (`rcnjax.loop`) runs: a registry of their declarations
(`rcnjax.algos.spec.AlgorithmSpec`), from which the config, the command line and the loop take everything they
know of an algorithm. Adding one is a module with its declaration and its algorithm, and a line in `ALGORITHMS`.

This package imports nothing of JAX: the algorithms themselves load when a run builds one.
"""

from __future__ import annotations

from rcnjax.algos.spec import AlgorithmSpec, resolve

ALGORITHMS: dict[str, str] = {
    "es": "rcnjax.algos.es_spec:ES_SPEC",  # Evolution Strategies: rcnjax's own, or an evosax strategy
    "ppo": "rcnjax.algos.ppo_spec:PPO_SPEC",  # PPO for the same policies
}
"""algo= name -> "module:attribute" of its `AlgorithmSpec`, read once, when `rcnjax.config` is first imported."""


def specs() -> dict[str, AlgorithmSpec]:
    """Every registered algorithm's declaration, by name, in registry order."""
    found = {name: resolve(target) for name, target in ALGORITHMS.items()}
    wrong = [name for name, spec in found.items() if spec.name != name]
    if wrong:
        raise ValueError(f"ALGORITHMS[{wrong[0]!r}] declares the name {found[wrong[0]].name!r}")
    return found


def make_algorithm(config, model, shares: int):
    """The algorithm `config` names (algo=) for `model`, its population (PPO: its envs) split into `shares`."""
    return config.algorithm.build(config, model, shares)
