# Two entry points for a fresh machine (see README "Quick start"): `make sim` and `make test`.
# Both create the virtual environment at .venv and reuse it while pyproject.toml is unchanged.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PYTEST_ARGS ?=
# The learning tests run again under each of these torch CPU kernel settings (ATEN_CPU_CAPABILITY):
# float results differ between kernels (AVX-512, AVX2, none), so a learning test that holds on
# one CPU's numbers only fails here, not on a user's machine.
KERNELS ?= default

.PHONY: setup sim test test-kernels test-robot-install lint docs clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "Python 3.11 or newer is needed, found " + sys.version.split()[0] + " (set PYTHON=/path/to/python3.11)")'
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --editable '.[all,dev]'
	@touch $(STAMP)

# The main job: the twin and the agent together for 60 s, then the session's summary.
sim: $(STAMP)
	$(BIN)/ease sim

# Lint, the whole test suite, then the learning tests under the other kernels. pytest's exit code
# 5 (nothing collected) is not a failure.
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest $(PYTEST_ARGS); rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc
	@$(MAKE) --no-print-directory test-kernels
	@$(MAKE) --no-print-directory test-robot-install

# The drivers-only install ('.[robot]') in a fresh venv runs `ease drive` and `ease doctor`.
test-robot-install:
	PYTHON=$(PYTHON) tests/install/robot_install.sh

test-kernels: $(STAMP)
	@for kernel in $(KERNELS); do \
		echo "== the learning tests again under ATEN_CPU_CAPABILITY=$$kernel"; \
		ATEN_CPU_CAPABILITY=$$kernel $(BIN)/python -m pytest -m learning -p no:cacheprovider || exit $$?; \
	done

lint: $(STAMP)
	$(BIN)/ruff check .

docs: $(STAMP)
	$(BIN)/python -m firmware_bridge.bus.describe > docs/topics.md

clean:
	rm -rf $(VENV) build *.egg-info
