PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: install test test-slow clean examples bench bench-quick bench-gym bench-c-split bench-procs bench-train bench-strategies bench-randomize robustness robustness-report ppo-vs-es ppo-speed solver-compare sweep-demo trials-demo two-process two-process-c reproduce reproduce-report reproduce-original

install:  ## create .venv and install rcnjax editable with its dev extras, at the pinned versions
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt --build-constraint constraints.txt -e '.[dev,all]'

test:  ## the default test run, on 2 worker processes (the tests marked slow are left out)
	$(PY) -m pytest -q -n 2

test-slow:  ## the long tests: learning runs, every task and strategy of the parametrised tests, the multi-process stops
	$(PY) -m pytest -q -m slow

bench:  ## generation speed side by side: rcnjax (MJX on 1 and all devices, C), brax's ES trainer, the MuJoCo C bound
	$(PY) benchmarks/bench.py

bench-quick:  ## a small version of bench (hopper, P=64, T=200), a few minutes
	$(PY) benchmarks/bench.py quick=true

bench-train:  ## wall time and final return of a 10M-timestep hopper run, rcnjax against brax's ES trainer
	$(PY) benchmarks/bench.py race timesteps=10000000

clean:
	rm -rf $(VENV) .pytest_cache *.egg-info

EXAMPLE := runs/hopper-rcn-example

examples:  ## the short hopper RCN run of experiments/examples: curve, rhythm, evaluation with video
	rm -rf $(EXAMPLE)
	$(PY) -m rcnjax.train config=experiments/hopper_rcn_example.yaml run_dir=$(EXAMPLE)
	$(PY) -m rcnjax.plot $(EXAMPLE) out=experiments/examples/hopper_rcn_curve.png
	$(PY) -m rcnjax.plot rhythm run=$(EXAMPLE) out=experiments/examples/hopper_rcn_rhythm.png
	$(PY) -m rcnjax.eval run=$(EXAMPLE) video=true out=experiments/examples/hopper_rcn_eval.json
	cp $(EXAMPLE)/metrics.csv experiments/examples/hopper_rcn.metrics.csv

solver-compare:  ## does the fast MJX solver (1, 4) change what ES learns? against (4, 50) on MJX and on MuJoCo C
	$(PY) experiments/solver_compare.py

sweep-demo:  ## HalfCheetah-v4 RCN, es.sigma x 3 trials at 1M timesteps as one program (sweep.es.sigma=), against its points one by one
	$(PY) experiments/sweep_demo.py

trials-demo:  ## hopper RCN trials=10 at 1M timesteps in one program, against single runs of its first two seeds
	$(PY) experiments/trials_demo.py

two-process:  ## hopper RCN on two processes on localhost against one process with two devices
	$(PY) experiments/two_process.py

two-process-c:  ## physics=c: two processes pinned one per core against one process on both cores (HalfCheetah-v4)
	$(PY) experiments/two_process.py c

bench-gym:  ## Gymnasium's tasks on C and MJX beside the C bound, gymnasium's vector envs and the brax tasks
	$(PY) benchmarks/gym_tasks.py

bench-procs:  ## physics=c as one process and as procs=N (one pinned process per core) beside the C bound and gym Sync
	$(PY) benchmarks/procs.py

bench-strategies:  ## every evosax strategy beside es=openai and es=paper, Swimmer-v4 and HalfCheetah-v4, RCN-32, 5 trials x 2M (resumable; JOBS=2, TRIALS=N, OUT=DIR)
	$(PY) benchmarks/strategies.py $(if $(JOBS),jobs=$(JOBS)) $(if $(TRIALS),trials=$(TRIALS)) $(if $(OUT),out=$(OUT))

bench-randomize:  ## what bodies that vary (randomize.*) cost a generation on physics=c, against the plain task (HalfCheetah-v4)
	$(PY) benchmarks/randomize_cost.py $(if $(POPULATION),population=$(POPULATION))

robustness:  ## the robustness study: every arch on HalfCheetah-v4, Swimmer-v4, Walker2d-v4 evaluated off its training body, randomised training, rhythm (long, resumable; CELLS=a,b)
	$(PY) experiments/robustness/study.py $(if $(CELLS),cells=$(CELLS))
	$(PY) experiments/robustness/report.py

robustness-report:  ## experiments/robustness/report.md and its figures from the study's cells
	$(PY) experiments/robustness/report.py

ppo-vs-es:  ## PPO against ES on HalfCheetah-v4 and Hopper-v4, MLP-64 RCN-32 GRU-32, 3 trials at 1M and 3M (long, resumable; CELLS=task/arch/steps,...)
	$(PY) experiments/ppo_vs_es.py $(if $(CELLS),cells=$(CELLS))

ppo-speed:  ## A PPO iteration's time at the defaults: rollout, update and env steps/s (CELLS=task/arch,...)
	$(PY) experiments/ppo_speed.py $(if $(CELLS),cells=$(CELLS))

bench-c-split:  ## physics=c: a generation's C steps inside and outside JAX against mujoco.rollout on the same trajectories
	$(PY) benchmarks/c_split.py

reproduce:  ## the paper's Figures 3-5 on Gymnasium's v4 tasks (es=paper, physics=c), resumable; CELLS=a,b PROTOCOL=quick JOBS=2
	$(PY) experiments/reproduce/run.py $(if $(CELLS),cells=$(CELLS)) $(if $(PROTOCOL),protocol=$(PROTOCOL)) $(if $(JOBS),jobs=$(JOBS))

reproduce-report:  ## figures and experiments/reproduce/report.md from the finished cells
	$(PY) experiments/reproduce/report.py

reproduce-original:  ## the authors' own code (CHECKOUT=a clone of vliu15/rcn at 933a7db) on HalfCheetah-v4, 2x10 trials to 2M
	$(PY) experiments/reproduce/original/run.py $(if $(CHECKOUT),checkout=$(CHECKOUT)) trials=10 timesteps=2000000 $(if $(JOBS),jobs=$(JOBS))
