# Everything a fresh machine needs: `make demo`, `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint bench mutation clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/springocp solve problems/arm_3dof_waypoints.yaml --out out/demo

test: $(STAMP)
	$(BIN)/ruff check springocp tests $(wildcard benchmarks)
	$(BIN)/python -m pytest -q -p no:cacheprovider -n 2 --dist loadfile

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check springocp tests $(wildcard benchmarks)

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py --out benchmarks/results

# mutmut on the core numerical modules (not part of `make test`; results in docs/testing.md).
# ARGS: e.g. ARGS="--only springocp/numerics/hermite.py --fresh"
mutation: $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,mutation]'
	$(BIN)/python tests/mutation/run.py $(ARGS)

clean:
	rm -rf $(VENV) out
