# Two commands do all set-up on a fresh machine:
#   make main   - the main job: paper reproduction and the benchmark into out/
#   make test   - the test suite (what CI runs via .ci/run)
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out

# Benchmark (docs/benchmark.md) and robustness sweep (docs/robustness.md) settings.  The
# targets regenerate out/ on purpose, so they pass --overwrite (the CLI refuses by default).
# `scripted` = every scripted policy (baselines.POLICY_NAMES, the one list).
BENCH_POLICIES  ?= scripted
BENCH_SCENARIOS ?= paper,paper_uncertain,paper_faults,chain5_faults
BENCH_EPISODES  ?= 10
# worker processes of the benchmark and the sweep (the units of work and the figures;
# the same files as 1): the 2 cores of the target machine
BENCH_WORKERS   ?= 2
ROB_POLICIES    ?= $(BENCH_POLICIES)
ROB_SCENARIOS   ?= paper
ROB_EPISODES    ?= 10
# the learned policies the benchmark flies beside the scripted ones (space-separated)
PPO_MODELS      ?= baselines/models/ppo_fleet baselines/models/ppo_fleet_pid baselines/models/ppo_paper

.PHONY: main test test-slow reproduce lint clean rl benchmark robustness bench distributed \
	test-distributed-pinned figures interop test-gym-floor

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[envs,test,fast]"
	touch $@

# The rl extra: the CPU build of torch first, so that stable-baselines3 finds it satisfied
# (a plain torch requirement would pull the CUDA build).
$(VENV)/.installed-rl: $(VENV)/.installed
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[rl]"
	touch $@

rl: $(VENV)/.installed-rl

# The distributed extra (Ray RLlib engine, Ray sweeps; docs/distributed.md), after the CPU
# torch as for rl.  It keeps the env's gymnasium; Ray's own pins (ray[rllib]: gymnasium
# 1.2.2) are tested in a second venv by test-distributed-pinned.
$(VENV)/.installed-distributed: $(VENV)/.installed-rl
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[distributed]"
	touch $@

distributed: $(VENV)/.installed-distributed

# TorchRL, SuperSuit and BenchMARL (docs/interop.md, tests/test_interop.py), after the CPU
# torch as for rl.  BenchMARL's own requirements would pull a newer, CUDA torch
# (torchvision): the constraint file keeps torch at the CPU build installed first.
$(VENV)/.installed-interop: $(VENV)/.installed-rl
	$(PY) -m pip install -q torch==2.13.0
	echo "torch==2.13.0" > $(VENV)/torch-pin.txt
	$(PY) -m pip install -q -c $(VENV)/torch-pin.txt -e ".[interop]" benchmarl
	touch $@

interop: $(VENV)/.installed-interop

# The env tests at the declared gymnasium floor (gymnasium>=1.1 in pyproject.toml), in a
# venv of their own: make_vec(..., "vector_entry_point") needs 1.1's AutoresetMode.
VENV_FLOOR ?= .venv-gymfloor
$(VENV_FLOOR)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV_FLOOR)
	$(VENV_FLOOR)/bin/python -m pip install -q --upgrade pip
	$(VENV_FLOOR)/bin/python -m pip install -q "gymnasium==1.1.*"
	$(VENV_FLOOR)/bin/python -m pip install -q -e ".[envs,test]" "gymnasium==1.1.*"
	touch $@

test-gym-floor: $(VENV_FLOOR)/.installed
	$(VENV_FLOOR)/bin/python -c "import gymnasium; print('gymnasium', gymnasium.__version__)"
	$(VENV_FLOOR)/bin/python -m pytest -q tests/test_gym_envs.py tests/test_pettingzoo_env.py \
	  tests/test_env_versions.py

VENV_PINNED ?= .venv-raypin
$(VENV_PINNED)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV_PINNED)
	$(VENV_PINNED)/bin/python -m pip install -q --upgrade pip
	$(VENV_PINNED)/bin/python -m pip install -q torch==2.13.0
	$(VENV_PINNED)/bin/python -m pip install -q -e ".[envs,test,fast,rl,distributed-pinned]"
	touch $@

# The RLlib/Ray tests and the env tests on the gymnasium that Ray pins (second venv).
test-distributed-pinned: $(VENV_PINNED)/.installed
	$(VENV_PINNED)/bin/python -c "import gymnasium, ray; print('gymnasium', gymnasium.__version__, 'ray', ray.__version__)"
	$(VENV_PINNED)/bin/python -m pytest -q tests/test_rllib.py tests/test_rllib_sampler.py tests/test_distributed.py \
	  tests/test_pettingzoo_env.py tests/test_gym_envs.py

# Policies of a run: $(1) plus ppo:M for each M of $(PPO_MODELS) whose model exists, when
# stable-baselines3 and torch are installed (found, not imported: the import alone takes
# ~3 s).
define with_ppo
POLICIES="$(1)"; \
if $(PY) -c "import importlib.util as u; raise SystemExit(not all(u.find_spec(m) for m in ('torch', 'stable_baselines3')))" 2>/dev/null; then \
  for m in $(PPO_MODELS); do \
    if [ -f "$$m/model.zip" ]; then POLICIES="$$POLICIES,ppo:$$m"; \
    else echo "note: no shipped model at $$m/model.zip"; fi; \
  done; \
else \
  echo "note: stable-baselines3 is not installed (make rl): running the scripted policies only"; \
fi
endef
# The numba kernels of the main job compiled into their on-disk cache (numba's cache=True,
# __pycache__ beside the sources) as the last install step: short runs of the reproduction
# and of the scripted benchmark (~20 s on 2 cores, once).  Without it the first run
# compiles them itself (the reproduction: 18 s instead of 4.6 s, measured).
$(VENV)/.compiled: $(VENV)/.installed auv_coord_env/dynamics/kernel.py \
                   auv_coord_env/control/compiled.py auv_coord_env/envs/fused.py
	$(PY) -m auv_coord_env reproduce --duration 1 --out $(OUT)/.compile/reproduction --quiet
	$(PY) -m auv_coord_env benchmark --policies scripted --scenarios paper,paper_faults \
	  --episodes 2 --duration 1 --out $(OUT)/.compile/benchmark --overwrite --quiet > /dev/null
	rm -rf $(OUT)/.compile
	touch $@

main: $(VENV)/.compiled
	@$(MAKE) --no-print-directory rl || echo "note: could not install the rl extra (torch==2.13.0, stable-baselines3); the benchmark runs without the learned policy"
	$(PY) -m auv_coord_env reproduce --out $(OUT)/reproduction
	@$(MAKE) --no-print-directory benchmark

benchmark: $(VENV)/.installed
	@$(call with_ppo,$(BENCH_POLICIES)); \
	set -x; $(PY) -m auv_coord_env benchmark --policies "$$POLICIES" \
	  --scenarios $(BENCH_SCENARIOS) --episodes $(BENCH_EPISODES) --seed 0 --out $(OUT)/benchmark \
	  --workers $(BENCH_WORKERS) --overwrite

robustness: $(VENV)/.installed
	@$(call with_ppo,$(ROB_POLICIES)); \
	set -x; $(PY) -m auv_coord_env robustness --policies "$$POLICIES" \
	  --scenarios $(ROB_SCENARIOS) --episodes $(ROB_EPISODES) --seed 0 --out $(OUT)/robustness \
	  --workers $(BENCH_WORKERS) --overwrite

# Environment speed beside MPE and VMAS -> benchmarks/RESULTS.md, scaling.png, results.json
# (~5 min on 2 cores).  torch (CPU build) before the bench extra: vmas depends on torch,
# and a plain torch requirement would pull the CUDA build.  BENCH_ARGS: e.g. --quick.
BENCH_ARGS ?=
bench: $(VENV)/.installed
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[envs,fast,rl,bench]"
	$(PY) benchmarks/bench_envs.py $(BENCH_ARGS)

reproduce: main

# The figures the docs embed (docs/figures/, PNG <= 150 KB each): the main job and the
# robustness sweep into $(OUT), then docs/make_figures.py picks and compresses them.
figures: $(VENV)/.installed
	@$(MAKE) --no-print-directory main
	@$(MAKE) --no-print-directory robustness ROB_SCENARIOS=paper,chain5
	$(PY) docs/make_figures.py --isolation $(OUT) docs/figures

# The suite installs the rl extra too (CPU torch first), so that the Stable-Baselines3
# checks, the training round trip and the shipped-model test run instead of skipping;
# if that install fails, those tests skip (and say so) and the rest still runs.
# The distributed extra likewise (the RLlib and Ray tests skip without it); then, unless
# PINNED=0, the RLlib/Ray tests again on Ray's pinned gymnasium (test-distributed-pinned);
# the interop extra too (tests/test_interop.py skips without it); and, unless FLOOR=0, the
# env tests at the gymnasium floor (test-gym-floor).
PINNED ?= 1
FLOOR ?= 1
test: $(VENV)/.installed
	@$(MAKE) --no-print-directory rl || echo "note: could not install the rl extra (torch==2.13.0, stable-baselines3); its tests will skip"
	@$(MAKE) --no-print-directory distributed || echo "note: could not install the distributed extra (ray==2.61.0); the RLlib and Ray tests will skip"
	@$(MAKE) --no-print-directory interop || echo "note: could not install torchrl/supersuit/benchmarl (make interop); tests/test_interop.py will skip"
	$(PY) -m pytest -q
	@if [ "$(FLOOR)" = 1 ]; then $(MAKE) --no-print-directory test-gym-floor; fi
	@if [ "$(PINNED)" = 1 ]; then \
	  if $(MAKE) --no-print-directory $(VENV_PINNED)/.installed; then \
	    $(MAKE) --no-print-directory test-distributed-pinned; \
	  else echo "note: could not install ray[rllib]==2.61.0 in $(VENV_PINNED): the tests on Ray's pinned gymnasium did not run"; fi; \
	fi

test-slow: $(VENV)/.installed
	@$(MAKE) --no-print-directory rl || echo "note: could not install the rl extra; its tests will skip"
	$(PY) -m pytest -q -m slow

# The lint gate: the pinned tools of the `lint` extra, the rules of pyproject.toml.
# mypy checks the RLlib engine against Ray's own types: with the distributed extra
# installed, as make test installs it (without Ray its types are Any, and the result of
# the gate would depend on what this venv happens to hold).  So lint needs Ray's wheel
# for this Python, as make test's RLlib tests do.
$(VENV)/.installed-lint: $(VENV)/.installed-distributed
	$(PY) -m pip install -q -e ".[lint]"
	touch $@

lint: $(VENV)/.installed-lint
	$(VENV)/bin/ruff check auv_coord_env baselines tests benchmarks
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) $(VENV_PINNED) $(VENV_FLOOR) $(OUT) .pytest_cache
