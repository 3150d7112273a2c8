PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench reference clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job on its built-in default: every shipped architecture at the thesis's speeds.
demo: $(STAMP)
	$(BIN)/archsim compare workloads/architectures/*.toml --speeds 1.25,1.5,2.5,3.5,4.25 --out results/demo

# Regenerate the committed reference copy of the thesis reproduction.
reference: $(STAMP)
	rm -rf results/reference/thesis
	$(BIN)/archsim reproduce thesis --out results/reference/thesis --store results/store/reference

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/run.py

clean:
	rm -rf $(VENV) build *.egg-info
