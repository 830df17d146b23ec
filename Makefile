# quarc: `make demo` and `make test` set up .venv on first use (Python 3.11+, PyPI reachable).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
EXTRAS ?= test,sim,models,eval,web
# llama-cpp-python builds from source; a native build crashes on CPUs that report AMX, so the
# CPU features are named instead of detected.
export CMAKE_ARGS ?= -DGGML_NATIVE=OFF -DGGML_AVX=ON -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON
export MUJOCO_GL ?= egl

.PHONY: demo test test-all test-slow install clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[$(EXTRAS)]'
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/quarc demo

# The import-linter contract of the layers (pyproject.toml), then the default selection:
# everything but the tests marked slow (well inside 30 minutes on 2 cores).
test: $(STAMP)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -m "not slow" --durations=15

# Only the slow ones (the real demo, full-physics replays, ...), and everything.
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

test-all: $(STAMP)
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) runs .pytest_cache
