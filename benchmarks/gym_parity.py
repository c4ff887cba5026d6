"""`python benchmarks/gym_parity.py c|mjx [TASK,...]`: the parity table of Gymnasium's tasks against gymnasium
itself: largest observation and reward deviations and the steps compared, over 20 steps (and on C over 200 steps
with termination off), by the `compare()` of tests/test_gym_tasks.py."""

import json
import pathlib
import sys
import warnings

warnings.filterwarnings("ignore")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from test_gym_tasks import compare  # noqa: E402

from rcnjax.tasks.gymnasium import NAMES, TASKS  # noqa: E402

physics = sys.argv[1]
for name in sys.argv[2].split(",") if len(sys.argv) > 2 else NAMES:
    row = {"task": name, "physics": physics, "20": compare(name, 20, physics=physics)}
    task = TASKS[name]
    if physics == "c" and (task.healthy_reward or task.healthy is None):  # InvertedPendulum-v4 always terminates
        row["200_no_termination"] = compare(name, 200, physics=physics, terminate=False)
    print(json.dumps(row), flush=True)
