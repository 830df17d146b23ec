# quarc: `make demo` and `make test` set up .venv on first use (Python 3.11+, PyPI reachable).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
EXTRAS ?= test,sim,models,eval,web,docs
# The worked plugin of docs/extending.md, installed beside quarc so that its test runs in make test.
EXAMPLE := examples/random-feasible-planner
# llama-cpp-python builds from source; a native build crashes on CPUs that report AMX, so the
# CPU features are named instead of detected.
export CMAKE_ARGS ?= -DGGML_NATIVE=OFF -DGGML_AVX=ON -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON
export MUJOCO_GL ?= egl

.PHONY: demo test test-fast test-all test-slow install docs clean

$(STAMP): pyproject.toml $(EXAMPLE)/pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[$(EXTRAS)]'
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e $(EXAMPLE)
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/quarc demo

# The import-linter contract of the layers (pyproject.toml), then the default selection:
# everything but the tests marked slow (well inside 30 minutes on 2 cores). It includes
# tests/test_docs.py (the site built with mkdocs build --strict, and opened in a browser) and the
# worked plugin's own tests.
test: $(STAMP)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -m "not slow" --durations=15 tests $(EXAMPLE)/tests

# The pure units (tests marked unit: the symbolic world, the task readers, the registries, the
# model backends without a server), for a developer between two edits: under a minute.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "unit and not slow" tests

# The documentation site, offline, into site/ (git-ignored): open site/index.html.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# Only the slow ones (the real demo, full-physics replays, ...), and everything.
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

test-all: $(STAMP)
	$(BIN)/python -m pytest -q tests $(EXAMPLE)/tests

clean:
	rm -rf $(VENV) runs .pytest_cache site
