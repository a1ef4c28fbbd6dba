# wetgran: one entry point for set-up, build, tests and the demo.
#   make test    create .venv, pip-install wetgran (plugin included), run the tests
#   make demo    the same set-up, then one yield-stress measurement
#   make docs    the same set-up, then the documentation site in docs/_build/html
# Override the environment with VENV=/path/to/venv, the Python with PYTHON=.
#
# The install is the one of `pip install .` (scikit-build-core runs
# CMakeLists.txt and puts the plugin into the package), made editable and
# without build isolation: the build requirements of pyproject.toml are
# installed into the venv first, and the CMake build directory $(BUILD) is
# kept, so a change of the C++ sources is rebuilt incrementally by the next
# `make` (through the stamp below).  Give each VENV its own BUILD.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
PY := $(BIN)/python
BUILD ?= build
PYTEST_ARGS ?=
STAMP := $(VENV)/.wetgran-installed
PLUGIN_SOURCES := CMakeLists.txt cmake/lammps_wheel.py $(wildcard lammps_plugin/*.cpp lammps_plugin/*.h)
# The editable install maps every module of the package to its file: a module
# added, removed or turned into a package needs a new install.  The list of
# modules is kept in $(MODULE_LIST), rewritten only when it changes.
MODULE_LIST := $(VENV)/.wetgran-modules
MODULES := $(sort $(shell find workflow/wetgran -name '*.py' -not -path '*/__pycache__/*'))
$(shell mkdir -p $(VENV) && echo '$(MODULES)' | cmp -s - $(MODULE_LIST) \
	|| echo '$(MODULES)' > $(MODULE_LIST))
DOCS_STAMP := $(VENV)/.wetgran-docs
DOCS_REQUIRES = $(shell $(PY) -c 'import shlex, tomllib; \
	print(shlex.join(tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["docs"]))')
BUILD_REQUIRES = $(shell $(PY) -c 'import shlex, tomllib; \
	print(shlex.join(tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"]))')

.PHONY: all venv install build test test-all lint demo docs bench wheel clean

all: install

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml $(PLUGIN_SOURCES) $(MODULE_LIST) | $(PY)
	$(PY) -m pip install --quiet $(BUILD_REQUIRES) cmake ninja
	$(PY) -m pip install --quiet --no-build-isolation \
		--config-settings=build-dir=$(BUILD) --editable ".[test]"
	touch $(STAMP)

venv: $(PY)
install: $(STAMP)
build: $(STAMP)

test: install
	$(BIN)/pytest $(PYTEST_ARGS)

test-all: install
	$(BIN)/pytest -m "" $(PYTEST_ARGS)

lint: install
	$(BIN)/ruff check workflow tests benchmarks cmake

demo: install
	$(BIN)/wetgran measure --phi 0.80 --eps 0.01 --length 20 --preset quick --seeds 4 --jobs 2 \
		--out demo/demo.h5 --figures demo

# the docs requirements (the `docs` extra of pyproject.toml) next to the editable
# install; warnings are errors
$(DOCS_STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet $(DOCS_REQUIRES)
	touch $(DOCS_STAMP)

docs: install $(DOCS_STAMP)
	$(BIN)/sphinx-build -W -b html docs docs/_build/html

bench: install
	$(PY) benchmarks/bench_pair.py

# sdist and wheel in dist/ (isolated build against the pinned lammps wheel)
wheel: $(PY)
	$(PY) -m pip install --quiet build
	$(PY) -m build --outdir dist .

clean:
	rm -rf $(BUILD) dist workflow/wetgran/_plugin docs/_build
