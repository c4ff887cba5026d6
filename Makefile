PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: install test test-slow clean examples bench bench-quick bench-train solver-compare trials-demo two-process

install:  ## create .venv and install rcnjax editable with its dev extras, at the pinned versions
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'

test:  ## the default test run, on 2 worker processes (learning tests marked slow are left out)
	$(PY) -m pytest -q -n 2

test-slow:  ## the long learning tests
	$(PY) -m pytest -q -m slow

bench:  ## generation speed side by side: rcnjax (MJX on 1 and all devices, C), brax's ES trainer, the MuJoCo C bound
	$(PY) -m rcnjax.bench

bench-quick:  ## a small version of bench (hopper, P=64, T=200), a few minutes
	$(PY) -m rcnjax.bench quick=true

bench-train:  ## wall time and final return of a 10M-timestep hopper run, rcnjax against brax's ES trainer
	$(PY) -m rcnjax.bench race timesteps=10000000

clean:
	rm -rf $(VENV) .pytest_cache *.egg-info

EXAMPLE := runs/hopper-rcn-example

examples:  ## the short hopper RCN run of experiments/examples: curve, rhythm, evaluation with video
	rm -rf $(EXAMPLE)
	$(PY) -m rcnjax.train config=experiments/hopper_rcn_example.yaml run_dir=$(EXAMPLE)
	$(PY) -m rcnjax.plot $(EXAMPLE) out=experiments/examples/hopper_rcn_curve.png
	$(PY) -m rcnjax.plot rhythm run=$(EXAMPLE) out=experiments/examples/hopper_rcn_rhythm.png
	$(PY) -m rcnjax.eval run=$(EXAMPLE) video=true
	cp $(EXAMPLE)/metrics.csv experiments/examples/hopper_rcn.metrics.csv
	cp $(EXAMPLE)/eval.json experiments/examples/hopper_rcn_eval.json

SOLVER := runs/solver
SOLVER_DEFAULT := solver.iterations=4 solver.ls_iterations=50

solver-compare:  ## learning curves of the tuned MJX solver (1, 4) against brax's model default (4, 50), same seeds
	rm -rf $(SOLVER)
	$(PY) -m rcnjax.train env=hopper arch=rcn trials=2 timesteps=300000 run_dir=$(SOLVER)/hopper-tuned
	$(PY) -m rcnjax.train env=hopper arch=rcn trials=2 timesteps=300000 $(SOLVER_DEFAULT) run_dir=$(SOLVER)/hopper-default
	$(PY) -m rcnjax.train env=halfcheetah arch=rcn trials=2 timesteps=200000 run_dir=$(SOLVER)/halfcheetah-tuned
	$(PY) -m rcnjax.train env=halfcheetah arch=rcn trials=2 timesteps=200000 $(SOLVER_DEFAULT) run_dir=$(SOLVER)/halfcheetah-default
	$(PY) -m rcnjax.plot $(SOLVER)/hopper-tuned $(SOLVER)/hopper-default $(SOLVER)/halfcheetah-tuned $(SOLVER)/halfcheetah-default out=experiments/solver/curves.png
	for r in hopper-tuned hopper-default halfcheetah-tuned halfcheetah-default; do cp $(SOLVER)/$$r/summary.csv experiments/solver/$$r.summary.csv; cp $(SOLVER)/$$r/metrics.csv experiments/solver/$$r.metrics.csv; done

trials-demo:  ## hopper RCN trials=10 at 1M timesteps in one program, against single runs of its first two seeds
	$(PY) experiments/trials_demo.py

two-process:  ## hopper RCN on two processes on localhost against one process with two devices
	$(PY) experiments/two_process.py
