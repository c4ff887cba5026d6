"""Under several processes every process builds its tasks' MJX models where it can read them (MJX alone would put
them on process 0's device)."""

import subprocess
import sys

from rcnjax.procs import free_port
from test_distributed import with_devices

# Each process: a brax task whose constructor changes static solver fields (Ant on MJX: opt.solver, iterations 1),
# and a Gymnasium task on MJX stepped inside jit; it prints what it read.
SCRIPT = """
import sys
import jax
import numpy as np
jax.config.update("jax_cpu_collectives_implementation", "gloo")
jax.distributed.initialize(sys.argv[1], num_processes=2, process_id=int(sys.argv[2]))
from rcnjax.tasks.registry import make_env

ant = make_env("ant", physics="mjx").unwrapped
assert np.allclose(np.asarray(ant.sys.qpos0), ant.sys.mj_model.qpos0)
assert int(ant.sys.opt.iterations) == 1  # the constructor's replacement, kept
pendulum = make_env("InvertedPendulum-v4", physics="mjx")
state = jax.jit(pendulum.step)(jax.jit(pendulum.reset)(jax.random.PRNGKey(0)), np.full(1, 0.5, np.float32))
print("READ", jax.process_index(), np.asarray(state.obs).tolist(), float(state.reward))
"""


def test_each_process_reads_its_tasks_models():
    coordinator = f"127.0.0.1:{free_port()}"
    env = with_devices(1)
    processes = [subprocess.Popen([sys.executable, "-c", SCRIPT, coordinator, str(i)], env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE) for i in range(2)]
    try:
        outputs = [p.communicate(timeout=300) for p in processes]
    finally:
        for p in processes:
            p.kill()
    for p, (_, err) in zip(processes, outputs):
        assert p.returncode == 0, err[-3000:]
    reads = [[line.split(" ", 2)[2] for line in out.splitlines() if line.startswith("READ")] for out, _ in outputs]
    assert reads[0] == reads[1] and len(reads[0]) == 1
