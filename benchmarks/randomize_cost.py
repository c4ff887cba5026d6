"""`python benchmarks/randomize_cost.py [env=HalfCheetah-v4] [population=64] [rounds=2] [out=experiments/robustness/cost.md]`:
what bodies that vary cost a generation on physics=c: the plain task against `randomize.friction` (per-member model
values, no mj_setConst), `randomize.body_mass` (mj_setConst for each member at each reset) and all four quantities,
side by side in one process (rounds in turn; the fastest generation of each), as ratios to the plain task."""

import pathlib
import sys
from dataclasses import dataclass

from rcnjax import from_words
from rcnjax.options import parse
from rcnjax.timing import time_generation


@dataclass(frozen=True)
class Options:
    env: str = "HalfCheetah-v4"
    population: int = 64
    rounds: int = 2
    out: str = "experiments/robustness/cost.md"

CASES = {
    "plain": [],
    "randomize.friction=0.3": ["randomize.friction=0.3"],
    "randomize.body_mass=0.2": ["randomize.body_mass=0.2"],
    "all four": ["randomize.body_mass=0.2", "randomize.friction=0.3", "randomize.actuator_gain=0.1",
                 "randomize.damping=0.2"],
}


def main(argv: list[str]) -> int:
    options = parse(Options, argv, example="env=HalfCheetah-v4 population=64")
    base = [f"env={options.env}", f"population={options.population}", "eval_episodes=1", "physics=c"]
    seconds = {name: [] for name in CASES}
    for _ in range(options.rounds):
        for name, words in CASES.items():
            seconds[name].append(time_generation(from_words([*base, *words])[0], repeats=2)["generation_seconds"])
    best = {name: min(times) for name, times in seconds.items()}
    lines = [f"# What bodies that vary cost a generation ({options.env}, P={options.population}, physics=c)", "",
             f"`python benchmarks/randomize_cost.py {' '.join(argv)}`".replace(" `", "`"), "",
             "Side by side in one process, the fastest of each case's generations over the rounds (the machine is "
             "shared: compare the ratios, not the seconds).", "",
             "| case | seconds per generation (fastest) | ratio to plain |", "|---|---|---|"]
    lines += [f"| {name} | {best[name]:.3f} | {best[name] / best['plain']:.2f} |" for name in CASES]
    text = "\n".join(lines) + "\n"
    pathlib.Path(options.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
