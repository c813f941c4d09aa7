# letac: `make demo` and `make test` work on a fresh clone.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH_VERSION ?= 2.13.0

.PHONY: venv extras demo test test-slow bench lint fmt clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip>=24,<27"
	# torch first, from the local CPU build; the package's range accepts it.
	$(BIN)/python -m pip install -q "torch==$(TORCH_VERSION)"
	$(BIN)/python -m pip install -q -e ".[learn,dev,bench]"
	# qpth (the authors' layer, the baseline of `letac bench mpc-layer`) pins numpy<2 in its
	# metadata but runs with numpy 2: install it without its dependencies.
	$(BIN)/python -m pip install -q --no-deps "qpth==0.0.18"
	@touch $(STAMP)

# Optional extras (the Rerun viewer SDK); `make test` skips their tests, naming this target, without them.
extras: $(STAMP)
	$(BIN)/python -m pip install -q -e ".[viz]"

demo: $(STAMP)
	$(BIN)/letac demo --out runs/demo

test: $(STAMP)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/letac bench all --json

lint: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/mypy
	$(BIN)/lint-imports

fmt: $(STAMP)
	$(BIN)/ruff format src tests
	$(BIN)/ruff check --fix src tests

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
