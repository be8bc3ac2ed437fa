# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv and installs what it needs.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_CONTROLLER ?= $(shell test -f assets/policies/panodp/meta.json && echo panodp || echo goal)

.PHONY: demo test install clean-venv

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

# Circle-swap, N = 64, one map, on the CPU: prints the metrics table.
demo: $(STAMP)
	JAX_PLATFORMS=$${JAX_PLATFORMS:-cpu} $(BIN)/panodp eval --controller $(DEMO_CONTROLLER) --agents 64 \
		--density 1.0 --speed 2.0 --maps 1 --seed 0 --json out/demo.json

test: $(STAMP)
	JAX_PLATFORMS=$${JAX_PLATFORMS:-cpu} $(BIN)/pytest -q

clean-venv:
	rm -rf $(VENV)
