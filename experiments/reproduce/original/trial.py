"""One trial of the authors' code (a checkout of vliu15/rcn at 933a7db) on Gymnasium's v4 tasks, in its own
process: `python trial.py CHECKOUT WORKDIR ENV MODEL TIMESTEPS SEED STREAM`.

Their code runs as it is, with three things set from outside it: the `gym` module (`gym_shim`), their
`rcn_params['n_use_bias'] = False` (Figure 3's RCN without biases; set at import, before the model is built), and
the random streams: their `es/evostra.py` calls `np.random.seed(0)` at import, so every trial of the code as it
runs shares one noise stream (STREAM=shared); STREAM=own reseeds numpy with SEED + 1 after that import (none of them the shared stream). The env's first
reset, its action space and Python's `random` (their exploration) are seeded with SEED in both (the old gym drew
them from the operating system). Their `--collect_data` log (every episode's timesteps and return) is written to
WORKDIR/data/, their weights to WORKDIR/weights/ (the working directory is WORKDIR).
"""

import os
import random
import sys

import numpy as np

import gym_shim


def main(checkout: str, workdir: str, env: str, model: str, timesteps: str, seed: str, stream: str) -> int:
    sys.modules["gym"] = gym_shim
    gym_shim.SEED = int(seed)
    sys.path.insert(0, os.path.abspath(checkout))
    os.makedirs(workdir, exist_ok=True)
    os.chdir(workdir)
    import config  # their config.py

    config.rcn_params["n_use_bias"] = False
    from es.wrapper import EvolutionaryStrategyWrapper  # imports es/evostra.py: np.random.seed(0)
    from utils.cli_parser import arg_parser

    random.seed(int(seed))
    if stream == "own":
        np.random.seed(int(seed) + 1)  # seed 0 would be the shared stream
    args = arg_parser().parse_args(["--env", env, "--model", model, "--num_timesteps", timesteps, "--collect_data"])
    agent = EvolutionaryStrategyWrapper(args)
    try:
        agent.train(args.num_iters)
    except SystemExit:  # their code exits once it passes 1.05 x its timesteps
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
