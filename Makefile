# make demo | make test | make test-all | make test-kernels | make bench | make docs   (each creates .venv and installs first)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-all test-kernels bench bench-corpus batch docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# bytecode compiled as a regular pip install would (an editable checkout under
# PYTHONDONTWRITEBYTECODE=1 never gets any: every run then compiles mrdesign again, ~50 ms)
$(STAMP): pyproject.toml $(wildcard mrdesign/solvers/_native/*) | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev,plot]'
	$(BIN)/python -m compileall -q mrdesign
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/mrdesign synth specs/paper.yaml --out out/paper --check

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m ''

# the suite with two of OpenBLAS's kernel families, as two different CPUs would pick them:
# Algorithm 1's paths amplify rounding, so a test tuned on one machine can fail on another
test-kernels: $(STAMP)
	OPENBLAS_CORETYPE=Haswell $(BIN)/python -m pytest -q -p no:cacheprovider
	OPENBLAS_CORETYPE=Sandybridge $(BIN)/python -m pytest -q -p no:cacheprovider

batch: $(STAMP)
	$(BIN)/mrdesign batch specs --out out/batch --junit out/batch.xml --summary out/batch.json

bench: $(STAMP)
	$(BIN)/python -m compileall -q mrdesign
	$(BIN)/python bench/run.py
	$(BIN)/python bench/convergence.py
	$(BIN)/python bench/families.py
	$(BIN)/python bench/rates.py
	$(BIN)/python docs/generate.py

# the real-plant corpus (bench/plants/), each plant designed with its bound: about half an hour
bench-corpus: $(STAMP)
	$(BIN)/python bench/run.py --corpus
	$(BIN)/python docs/generate.py

# the parts of README.md and docs/ made from the code and from bench/results/
docs: $(STAMP)
	$(BIN)/python docs/generate.py

clean:
	rm -rf out .pytest_cache build *.egg-info
