# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv and installs what it needs.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The default PanoDP policy (panodp_mjx/resources.py DEFAULT_POLICIES) if present, with the cameras it was trained
# with (four 64 x 64: N = 64 in ~1.5 min on two CPU cores; `--camera-width 32` is faster and worse, README), else the
# goal-seeking reference controller.
DEMO_ARGS ?= $(shell test -f assets/policies/paper5k_it1179/panodp/meta.json && echo "--controller panodp" \
	|| echo "--controller goal")

.PHONY: demo test test-slow install clean-venv

# Exact versions from requirements.lock (pip constraints): every install gets the versions results were made with.
LOCK := requirements.lock

.PHONY: lock

$(STAMP): pyproject.toml $(LOCK)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c $(LOCK) -e '.[test]'
	touch $(STAMP)

# Re-resolve the newest versions pyproject.toml allows into a scratch venv and write them to requirements.lock.
# (freeze --all: setuptools is a test dependency, which plain pip freeze leaves out; pip itself is not pinned.)
lock:
	rm -rf .venv-lock && $(PY) -m venv .venv-lock && .venv-lock/bin/pip install -q -e '.[test]'
	{ sed -n '1,3p' $(LOCK); .venv-lock/bin/pip freeze --all | grep -v '^-e \|^panodp\|^pip=='; } > $(LOCK).new
	mv $(LOCK).new $(LOCK) && rm -rf .venv-lock

install: $(STAMP)

# Circle-swap, N = 64, one map, on the CPU: prints the metrics table.
demo: $(STAMP)
	JAX_PLATFORMS=$${JAX_PLATFORMS:-cpu} $(BIN)/panodp eval $(DEMO_ARGS) --agents 64 \
		--density 1.0 --speed 2.0 --maps 1 --seed 0 --json out/demo.json

# Two pytest-xdist workers (the CI machine has two cores); one test file per worker keeps module fixtures shared.
# `make test`: the default suite (tests marked `slow` left out); `make test-slow`: the end-to-end tests marked
# `slow` (wheel install, kill -9 and resume, two devices, every planner's scenes, a whole video, the margin table).
# CI (.ci/run) runs both.
PYTEST = JAX_PLATFORMS=$${JAX_PLATFORMS:-cpu} $(BIN)/pytest -q -n $${TEST_WORKERS:-2} --dist loadfile
test: $(STAMP)
	$(PYTEST) -m "not slow"

test-slow: $(STAMP)
	$(PYTEST) -m slow

clean-venv:
	rm -rf $(VENV)
