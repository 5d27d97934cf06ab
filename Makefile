# Two commands do all set-up on a fresh machine:
#   make main   - the main job: paper reproduction (and the benchmark) into out/
#   make test   - the test suite (what CI runs via .ci/run)
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out

.PHONY: main test test-slow reproduce lint clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[envs,test,fast]"
	touch $@

main: $(VENV)/.installed
	$(PY) -m auv_coord_env reproduce --out $(OUT)/reproduction

reproduce: main

test: $(VENV)/.installed
	$(PY) -m pytest -q

test-slow: $(VENV)/.installed
	$(PY) -m pytest -q -m slow

lint: $(VENV)/.installed
	$(PY) -m pip install -q ruff mypy
	$(VENV)/bin/ruff check auv_coord_env baselines tests
	$(VENV)/bin/mypy auv_coord_env --ignore-missing-imports

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
