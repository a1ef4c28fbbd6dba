# wetgran: one entry point for set-up, build, tests and the demo.
#   make test    create .venv, install, build the plugin, run the tests
#   make demo    the same set-up, then one yield-stress measurement
# Override the environment with VENV=/path/to/venv, the Python with PYTHON=.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
PY := $(BIN)/python
BUILD ?= build
PYTEST_ARGS ?=
STAMP := $(VENV)/.wetgran-installed

.PHONY: all venv install build test test-all lint demo bench clean

all: build

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e ".[test]" cmake
	touch $(STAMP)

venv: $(PY)
install: $(STAMP)

build: $(STAMP)
	$(BIN)/cmake -S . -B $(BUILD) -DPython3_EXECUTABLE=$(abspath $(PY)) >/dev/null
	$(BIN)/cmake --build $(BUILD) -j 2

test: build
	$(BIN)/pytest $(PYTEST_ARGS)

test-all: build
	$(BIN)/pytest -m "" $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check workflow tests benchmarks

demo: build
	$(BIN)/wetgran measure --phi 0.80 --eps 0.01 --length 20 --preset quick --seeds 4 --jobs 2 \
		--out demo/demo.h5 --figures demo

bench: build
	$(PY) benchmarks/bench_pair.py

clean:
	rm -rf $(BUILD) workflow/wetgran/_plugin
