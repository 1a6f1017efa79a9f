# Set-up and main jobs. Each target creates .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
GL_PACKAGES := libegl-mesa0 libgl1-mesa-dri libosmesa6

# Stage 2 of .ci/run: the [train] and [video] extras in their own venv.
XVENV := .venv-train
XSTAMP := $(XVENV)/.installed

# Stage 3: the lowest versions pyproject.toml states for Gymnasium, MuJoCo and SB3.
LVENV := .venv-low
LSTAMP := $(LVENV)/.installed
LOWEST := gymnasium==1.1.0 mujoco==3.5.0 stable-baselines3==2.8.0
LOWEST_TESTS := tests/test_env.py tests/test_vector.py tests/test_safe_load.py \
	tests/test_cli_errors.py tests/test_evaluate.py tests/test_train_robust.py \
	tests/test_ecosystem.py tests/test_vec_env.py

# reproduce-benchmark: the exact versions of the published numbers (constraints/published.txt,
# written by `make constraints` from the venv that produced them) in their own venv
PVENV := .venv-repro
PSTAMP := $(PVENV)/.installed
CONSTRAINTS := constraints/published.txt

# Stages 5 and 6: the optional simulators, each extra in its own venv (ray[rllib] pins
# its own Gymnasium).
WVENV := .venv-warp
WSTAMP := $(WVENV)/.installed
RVENV := .venv-rllib
RSTAMP := $(RVENV)/.installed

# extra_venv DIR,EXTRAS[,PACKAGES]: a fresh venv with torch's CPU wheel first, then the
# package editable with the space-separated EXTRAS (and PACKAGES pinned beside it); the
# recipe of the stamps $(DIR)/.installed of stages 2, 3, 5 and 6
comma := ,
space := $() $()
define extra_venv
$(PY) -m venv $(1)
	$(1)/bin/pip install -q --upgrade pip
	$(1)/bin/pip install -q torch==2.13.0
	$(1)/bin/pip install -q -e ".[$(subst $(space),$(comma),$(strip $(2)))]" $(3)
	touch $(1)/.installed
endef

.PHONY: demo test test-slow test-extras test-lowest test-warp test-rllib lint paper docs gl clean \
	versions constraints reproduce-benchmark

$(BIN)/python:
	$(PY) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/swcf demo

test: $(STAMP)
	@$(BIN)/python -m swcf_env.versions
	$(BIN)/python -m pytest -q

$(XSTAMP): pyproject.toml
	$(call extra_venv,$(XVENV),dev train video)

# rl_zoo3 train + enjoy, RecordVideo / VecVideoRecorder, the wheel in a fresh venv
test-extras: $(XSTAMP)
	@$(XVENV)/bin/python -m swcf_env.versions
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(XVENV)/bin/python -m pytest -q -m extras

$(LSTAMP): pyproject.toml
	$(call extra_venv,$(LVENV),dev,$(LOWEST))

# the API-level tests (env, vector env, loading, CLI, training guards) at the lower bounds
test-lowest: $(LSTAMP)
	@$(LVENV)/bin/python -m swcf_env.versions
	$(LVENV)/bin/python -m pytest -q $(LOWEST_TESTS)

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m "slow and not warp and not rllib"

$(WSTAMP): pyproject.toml
	$(call extra_venv,$(WVENV),dev warp)

# MuJoCo Warp on the CPU against MuJoCo C (the import first: a failed install is an error,
# not a skip)
test-warp: $(WSTAMP)
	@$(WVENV)/bin/python -m swcf_env.versions
	$(WVENV)/bin/python -c "import warp, mujoco_warp"
	$(WVENV)/bin/python -m pytest -q -m warp

$(RSTAMP): pyproject.toml
	$(call extra_venv,$(RVENV),dev rllib)

# RLlib PPO on SWCF-v0 (agents/rllib.py)
test-rllib: $(RSTAMP)
	@$(RVENV)/bin/python -m swcf_env.versions
	$(RVENV)/bin/python -c "import ray.rllib"
	$(RVENV)/bin/python -m pytest -q -m rllib

# one line: the resolved versions of mujoco, numpy, numba, torch, gymnasium, SB3, … in VENV
VENV_PY ?= $(BIN)/python
versions:
	@$(VENV_PY) -m swcf_env.versions

# record the versions of .venv (after the published numbers were made with it)
constraints: $(STAMP)
	{ echo "# The exact versions that produced the published numbers (README, docs/benchmark/,"; \
	  echo "# docs/paper-reproduction.md), from 'make constraints'; 'make reproduce-benchmark'"; \
	  echo "# installs them (pip install -c). torch: the CPU wheel, installed first."; \
	  $(BIN)/pip freeze --exclude-editable | sed 's/+cpu$$//' | grep -v '^swcf-env'; } > $(CONSTRAINTS)

$(PSTAMP): $(CONSTRAINTS) pyproject.toml
	$(PY) -m venv $(PVENV)
	$(PVENV)/bin/pip install -q --upgrade pip
	$(PVENV)/bin/pip install -q -c $(CONSTRAINTS) torch==2.13.0
	$(PVENV)/bin/pip install -q -c $(CONSTRAINTS) -e ".[dev,train]"
	touch $(PSTAMP)

# rerun the published benchmark with the published versions; compare episode by episode
reproduce-benchmark: $(PSTAMP)
	@$(PVENV)/bin/python -m swcf_env.versions
	$(PVENV)/bin/python -m benchmarks.reproduce --out out/reproduce

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

paper: $(STAMP)
	$(BIN)/swcf paper

docs: $(STAMP)
	$(BIN)/swcf docs

# Debian's GL libraries for headless rendering (MUJOCO_GL=egl or osmesa).
# Installs them only when missing and only as root; otherwise prints what to do.
gl:
	@if dpkg -s $(GL_PACKAGES) >/dev/null 2>&1; then echo "GL libraries present"; \
	elif [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq $(GL_PACKAGES); \
	else echo "headless rendering needs: sudo apt-get install $(GL_PACKAGES)"; fi

clean:
	rm -rf $(VENV) $(XVENV) $(LVENV) $(WVENV) $(RVENV) $(PVENV) build dist *.egg-info
