"""Generations per host call: the same run at K = 1, 4, 16 generations per call (`generations_per_call`), side by
side in one process, on MJX and on C. `python benchmarks/calls.py [out=FILE] [timesteps=N]`: prints and writes a
markdown table of seconds per generation (the run's wall time over its generations, compile excluded) and the ratio to K=1,
and checks that every K gives the same metrics (wall-clock columns aside)."""

from __future__ import annotations

import sys

from rcnjax import config as config_lib
from rcnjax.algos.es import WALL_CLOCK_COLUMNS
from rcnjax.loop import train

CASES = (  # (label, words): small and short generations, where the host's share of a generation is largest
    ("inverted_pendulum mjx, population 16", ["env=inverted_pendulum", "physics=mjx", "population=16",
                                              "episode_length=100", "eval_episodes=1"]),
    ("hopper mjx, population 16", ["env=hopper", "physics=mjx", "population=16", "episode_length=100",
                                   "eval_episodes=1"]),
    ("Hopper-v4 c, population 16", ["env=Hopper-v4", "physics=c", "population=16", "episode_length=100",
                                    "eval_episodes=1"]),
)
CALLS = (1, 4, 16)


def seconds_per_generation(words: list[str], generations: int, timesteps: int) -> tuple[float, list[dict]]:
    config, _ = config_lib.from_words([*words, f"timesteps={timesteps}"])
    result = train(config, launch=config_lib.Launch(generations_per_call=generations))
    rows = [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in result.metrics]
    return result.wall_seconds / len(result.metrics), rows


def main(argv: list[str]) -> None:
    args = dict(a.split("=", 1) for a in argv)
    timesteps = int(args.get("timesteps", 60_000))
    lines = ["| case | " + " | ".join(f"K={k} s/gen" for k in CALLS) + " | " + " | ".join(
        f"K={k} / K=1" for k in CALLS[1:]) + " | same metrics |", "|---" * (2 * len(CALLS)) + "|---|"]
    for label, words in CASES:
        times, rows = zip(*(seconds_per_generation(words, k, timesteps) for k in CALLS))
        same = all(r == rows[0] for r in rows)
        lines.append(f"| {label} | " + " | ".join(f"{t * 1e3:.1f} ms" for t in times) + " | " +
                     " | ".join(f"{t / times[0]:.2f}" for t in times[1:]) + f" | {same} |")
        print(lines[-1], flush=True)
    if "out" in args:
        with open(args["out"], "w") as file:
            file.write(f"`python benchmarks/calls.py {' '.join(argv)}` (timesteps={timesteps}; one run each, "
                       "the machine shared)\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
