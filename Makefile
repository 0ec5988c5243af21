# The two commands a newcomer needs: `make run` (the main job) and `make test` (the default suite).
# Both create .venv with a Python 3.12 found on this machine and install the project into it.
VENV := .venv
STAMP := $(VENV)/.installed
RUN_ROOT ?= runs/quick
export MUJOCO_GL ?= egl
export OMP_NUM_THREADS ?= 1

.PHONY: run test lint bench clean-venv

$(STAMP): pyproject.toml
	@PY=$$(scripts/find_python.sh) || exit 1; \
	  [ -x $(VENV)/bin/python ] || $$PY -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet -e '.[dev,ray]'
	@touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/siamgrasp run --root $(RUN_ROOT)

test: $(STAMP)
	@cache=$$(mktemp -d); \
	  HF_HUB_OFFLINE=1 HF_DATASETS_CACHE=$$cache $(VENV)/bin/python -m pytest -q; rc=$$?; \
	  rm -rf $$cache; exit $$rc

lint: $(STAMP)
	$(VENV)/bin/ruff format --check siamgrasp tests benchmarks
	$(VENV)/bin/ruff check siamgrasp tests benchmarks

clean-venv:
	rm -rf $(VENV)
