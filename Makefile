# prodrive: two commands on a fresh machine.
#   make test   create .venv, install, lint (ruff check + format check), run the default test suite
#   make demo   create .venv, install, run the main job (see README)
PYTHON ?= python3
VENV ?= .venv
# The CPU wheel of torch 2.13.0 lies on disk on the project's machines. A venv that already has a torch
# (for example a CUDA build a GPU user installed first) keeps it.
TORCH_SPEC ?= torch==2.13.0
BIN := $(VENV)/bin
STAMP := $(VENV)/.prodrive-installed
DEMO_OUT ?= demo_out
PYTEST_ARGS ?=

.PHONY: install lint test demo bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@if $(BIN)/python -c "import torch" 2>/dev/null; then \
	  echo "keeping the installed torch: $$($(BIN)/python -c 'import torch; print(torch.__version__)')"; \
	  $(BIN)/pip install -q -e ".[dev]"; \
	else \
	  $(BIN)/pip install -q "$(TORCH_SPEC)" -e ".[dev]"; \
	fi
	@touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

test: $(STAMP) lint
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

demo: $(STAMP)
	$(BIN)/prodrive demo --out $(DEMO_OUT) $(if $(QUICK),--quick,)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_world.py

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
