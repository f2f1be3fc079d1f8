# `make test` and `make demo` work on a fresh machine with only Python 3.11+ and make.
# `make demo` runs the validation of the synthetic sample recordings in data/ (`make verify`: the
# paper's verification).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test test-fast lint demo verify urdf motionview-urdf bench install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# The compiled RK4 loop (native/) is built against the Pinocchio just installed, without build
# isolation, so that both read the same model format; handdyn falls back to Python without it.
# Quoted: an unquoted '>=' is a shell redirection (it would drop the bound and write a file '=2.0').
NATIVE_BUILD := 'scikit-build-core>=0.10' 'nanobind>=2.0' cmeel-eigen 'cmake>=3.18' ninja

$(STAMP): $(BIN)/python pyproject.toml native/pyproject.toml native/CMakeLists.txt native/src/rk4.cpp native/src/revolute_rnea.hpp
	$(BIN)/python -m pip install --quiet -e '.[test,muscles]'
	$(BIN)/python -m pip install --quiet $(NATIVE_BUILD)
	$(BIN)/python -m pip install --quiet --no-build-isolation ./native
	touch $(STAMP)

install: $(STAMP)

test: lint
	$(BIN)/python -m pytest

# The unit tests without the end-to-end and browser runs (a minute instead of five).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow and not browser"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

demo: $(STAMP)
	$(BIN)/handdyn validate data --out out/validation --force

# Regenerate urdf/right_hand.urdf from the parameter table handdyn/data/right_hand.toml.
urdf: $(STAMP)
	$(BIN)/python -m handdyn.urdf_builder urdf/right_hand.urdf
	$(BIN)/python -m handdyn.urdf_builder --tmc2 urdf/right_hand_tmc2.urdf

# Regenerate urdf/motionview_hand.urdf (and its table of numbers) from the authors' MotionView
# file, read in place; it is not part of the project.
MDL ?= ../shared/reference/motionview/Biomechanical_model_final_version_lateral_pinch.mdl
motionview-urdf: $(STAMP)
	$(BIN)/python -m handdyn.motionview $(MDL) urdf/motionview_hand.urdf

clean:
	rm -rf $(VENV) out test-artifacts

# Benchmarks run on demand, not in CI.
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	$(BIN)/python benchmarks/bench_dynamics.py

verify: $(STAMP)
	$(BIN)/handdyn verify --out out/verification --force
