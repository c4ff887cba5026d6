"""`make two-process`: hopper RCN on two processes on localhost (one CPU device each, gloo collectives) against
one process with two devices; writes experiments/scale/two_process.json (wall times, identical metrics or not).

`python experiments/two_process.py c` (`make two-process-c`): the same on physics=c (HalfCheetah-v4, MLP-64,
P=256), each of the two processes pinned to its own core, against one process stepping on both cores through its
threads; writes experiments/scale/two_process_c.json. One process on physics=c uses one device, the two use two, so
their metrics agree to float rounding, not bit for bit (the ES update sums in another order)."""

import json
import os
import pathlib
import shutil
import socket
import sys
import time

C_MODE = sys.argv[1:] == ["c"]
RUNS = pathlib.Path("runs/two-process-c" if C_MODE else "runs/two-process")
ARGS = (["env=HalfCheetah-v4", "arch=mlp", "physics=c", "population=256", "timesteps=1300000", "compile_cache=off"]
        if C_MODE else ["env=hopper", "arch=rcn", "timesteps=300000"])
from rcnjax import campaign  # noqa: E402
from rcnjax.algos.es import WALL_CLOCK_COLUMNS as IGNORED  # noqa: E402
from rcnjax.run_folder import RunFolder  # noqa: E402


def launch(args, run_dir, devices, core=None):
    env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}"}
    return campaign.start(args, run_dir, core, env)


def rows(run_dir):
    return [{k: v for k, v in r.items() if k not in IGNORED} for r in RunFolder(run_dir).raw_rows()]


def main():
    shutil.rmtree(RUNS, ignore_errors=True)
    start = time.perf_counter()
    single = launch(ARGS, RUNS / "single", 2)
    out, err = single.communicate()
    single_wall = time.perf_counter() - start
    assert single.returncode == 0, err[-2000:]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.perf_counter()
    processes = [launch([*ARGS, f"dist.coordinator=127.0.0.1:{port}", "dist.num_processes=2", f"dist.process_id={i}"],
                        RUNS / "dist", 1, i if C_MODE else None)
                 for i in range(2)]
    outputs = [p.communicate() for p in processes]
    dist_wall = time.perf_counter() - start
    assert all(p.returncode == 0 for p in processes), outputs[0][1][-2000:] + outputs[1][1][-2000:]
    a, b = rows(RUNS / "single"), rows(RUNS / "dist")
    report = {"args": ARGS, "generations": len(a), "metrics_identical": a == b,
              "single_process_two_devices_wall_seconds": single_wall, "two_processes_wall_seconds": dist_wall,
              "single_done": out.strip().splitlines()[-1], "dist_done": outputs[0][0].strip().splitlines()[-1]}
    out_dir = pathlib.Path("experiments/scale")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / ("two_process_c.json" if C_MODE else "two_process.json")).write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
