#!/bin/bash
# equal_runs.sh CLONE OUT: short runs of the experiments' configs and two reproduction cells with the code of the
# clone CLONE, into OUT/<name>; run it for two commits and compare with compare_runs.py.
clone=$1; out=$2; here=$(cd "$(dirname "$0")/../.." && pwd); mkdir -p "$out"
run() { name=$1; shift; [ -f "$out/$name/metrics.csv" ] && return; rm -rf "$out/$name"
  PYTHONPATH=$clone nice -n 2 "$here/.venv/bin/python" -m rcnjax.train "$@" run_dir="$out/$name" > "$out/$name.log" 2>&1; }
C=$here/experiments
run swimmer-rcn-cell config=$C/reproduce/cells/full/Swimmer-v4-rcn/config.json timesteps=60000
run hc-rcn-paper-code-cell config=$C/reproduce/cells/full/HalfCheetah-v4-rcn-paper-code/config.json timesteps=60000
run hopper-example config=$C/hopper_rcn_example.yaml timesteps=60000
run hopper-2m config=$C/hopper_rcn_2m.yaml timesteps=60000
run ip-rcn config=$C/inverted_pendulum_rcn.yaml timesteps=30000
run ip-mlp config=$C/inverted_pendulum_mlp.yaml timesteps=30000
run hc-trials env=halfcheetah trials=2 timesteps=40000
run hopper-mjx env=hopper physics=mjx population=16 episode_length=100 eval_every=2 timesteps=6000
run swimmer-sep-cma env=Swimmer-v4 es.name=evosax:Sep_CMA_ES population=16 timesteps=40000
run swimmer-open-es env=Swimmer-v4 es.name=evosax:Open_ES population=16 trials=2 timesteps=40000
run ip-sweep env=inverted_pendulum sweep.es.sigma=0.02,0.05 timesteps=20000
run ppo-hc algo=ppo env=HalfCheetah-v4 arch=rcn timesteps=6144 eval_every=1
run ppo-hopper-mjx algo=ppo env=hopper physics=mjx arch=mlp ppo.num_envs=8 ppo.num_steps=16 ppo.num_minibatches=4 episode_length=100 eval_every=1 timesteps=512
