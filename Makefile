# From a fresh clone: `make demo` runs the paper's protocol on a synthetic traverse pair,
# `make test` runs the test suite, `make docs` builds the documentation. Each creates the
# virtual environment .venv when it is missing (the CPU build of PyTorch first, then the
# package with the extras the target needs), reuses it when present, and re-installs only
# when pyproject.toml has changed since the last install (a stamp file per target in .venv).
#
#   make test PYTHON=python3.12        the interpreter of a new .venv (remove .venv to switch)
#   make test-fast                     all but the tests marked slow (2 s or more each)
#   make test PYTEST_FLAGS="-x -k sweep"
#
# Without make, or in an environment of your own, README.md lists the same steps by hand.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PIP := $(BIN)/python -m pip install --quiet
PYTEST_FLAGS ?= -n auto

# On Linux, PyPI's torch wheels are multi-gigabyte CUDA builds. TORCH_VERSION's CPU build
# comes from pip's configured indexes when they hold it (this project's machines keep it on
# local disk), else from PyTorch's CPU wheel index.
TORCH_VERSION ?= 2.13.0
TORCH_CPU_INDEX ?= https://download.pytorch.org/whl/cpu

# The extras each target installs.
EXTRAS_demo := plot
EXTRAS_test := test,plot,io,distributed
EXTRAS_docs := docs

.PHONY: demo test test-fast lint docs

demo: $(VENV)/.installed-demo
	$(BIN)/skvprseq demo

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest $(PYTEST_FLAGS)

test-fast: $(VENV)/.installed-test
	$(BIN)/python -m pytest -m "not slow" $(PYTEST_FLAGS)

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

docs: $(VENV)/.installed-docs
	$(BIN)/sphinx-build -W --keep-going -j auto -b html docs docs/_build/html

# Empty when $(PYTHON) runs and is Python 3.11 or newer, else what is wrong with it; expanded
# only when .venv must be created (an existing .venv never needs $(PYTHON)).
python_problem = $(shell $(PYTHON) -c 'import sys; print("" if sys.version_info >= (3, 11) \
	else "is Python %d.%d" % sys.version_info[:2])' 2>/dev/null \
	|| echo "was not found or does not run")
python_error = $(PYTHON) $(python_problem): skvprseq needs Python 3.11 or newer; choose one \
	with PYTHON=, e.g. make $(firstword $(MAKECMDGOALS) demo) PYTHON=python3.12

$(VENV)/.cpu-torch:
	$(if $(python_problem),$(error $(python_error)))
	@echo "Creating $(VENV) with $$($(PYTHON) --version) and the CPU build of torch $(TORCH_VERSION)"
	@$(PYTHON) -m venv $(VENV)
	@$(PIP) "torch==$(TORCH_VERSION)+cpu" 2>/dev/null \
		|| $(PIP) "torch==$(TORCH_VERSION)" --index-url $(TORCH_CPU_INDEX)
	@touch $@

$(VENV)/.installed-%: pyproject.toml $(VENV)/.cpu-torch
	@echo "Installing skvprseq[$(EXTRAS_$*)] into $(VENV) (again whenever pyproject.toml changes)"
	@$(PIP) --editable ".[$(EXTRAS_$*)]"
	@touch $@
