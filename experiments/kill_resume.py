"""SIGKILL a training run at a random moment, resume it, and compare with an uninterrupted run of the same seed.

usage: python experiments/kill_resume.py [key=value ...]   (train overrides; default: a short hopper RCN run)
Writes experiments/examples/kill_resume.json.
"""

import json
import pathlib
import random
import signal
import sys
import time

from rcnjax import campaign  # noqa: E402
from rcnjax.algos.es import WALL_CLOCK_COLUMNS as WALL  # noqa: E402
from rcnjax.run_folder import RunFolder  # noqa: E402


def rows(run_dir):
    return RunFolder(run_dir).raw_rows()


def main():
    args = sys.argv[1:] or ["env=hopper", "arch=rcn", "timesteps=300000", "checkpoint_every=5", "seed=1"]
    root = pathlib.Path("runs/kill-resume")
    straight, killed = root / "straight", root / "killed"
    for d in (straight, killed):
        if d.exists():
            sys.exit(f"{d} exists; remove runs/kill-resume first")
    first, second = campaign.start(args, straight), campaign.start(args, killed)
    kill_at = random.Random(0).randint(8, 14)  # rows written before the kill; the kill lands mid-generation
    while len(rows(killed)) < kill_at:
        time.sleep(0.01)
    time.sleep(random.Random(1).uniform(0.0, 2.0))
    second.send_signal(signal.SIGKILL)
    second.communicate()
    rows_at_kill = len(rows(killed))
    resumed = campaign.train(args, killed)  # the folder holds a checkpoint: resume=
    assert resumed.status == 0, resumed.stderr[-2000:]
    out, err = first.communicate()
    assert first.returncode == 0, err[-2000:]
    a = [{k: v for k, v in r.items() if k not in WALL} for r in rows(straight)]
    b = [{k: v for k, v in r.items() if k not in WALL} for r in rows(killed)]
    result = {
        "args": args, "rows_when_killed": rows_at_kill, "rows_uninterrupted": len(a), "rows_resumed": len(b),
        "identical_except_wall_clock": a == b, "final_uninterrupted": a[-1], "final_resumed": b[-1],
        "resume_seconds": round(resumed.wall_seconds, 1),
    }
    out = pathlib.Path("experiments/examples/kill_resume.json")
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0 if a == b else 1


if __name__ == "__main__":
    sys.exit(main())
