PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: install test test-slow clean

install:  ## create .venv and install rcnjax editable with its dev extras, at the pinned versions
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'

test:  ## the default test run (learning tests marked slow are left out)
	$(PY) -m pytest -q

test-slow:  ## the long learning tests
	$(PY) -m pytest -q -m slow

clean:
	rm -rf $(VENV) .pytest_cache *.egg-info
