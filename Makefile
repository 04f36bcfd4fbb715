# mios-py — every target sets itself up from nothing (a fresh clone on a fresh machine).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
JONGODB_PKG := @jongodb/memory-server-bin-linux-x64-gnu
JONGODB := .tools/node_modules/$(JONGODB_PKG)/bin/jongodb

.PHONY: setup demo test check bench bench-all clean proto

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

$(JONGODB):
	mkdir -p .tools
	npm install --silent --no-audit --no-fund --prefix .tools $(JONGODB_PKG) || echo "WARNING: could not install $(JONGODB_PKG); MongoDB tests will be skipped loudly"

setup: $(STAMP) $(JONGODB)

demo: $(STAMP)
	$(PY) scripts/demo.py

test: $(STAMP) $(JONGODB)
	MIOS_JONGODB=$(abspath $(JONGODB)) $(PY) -m pytest -q -p no:cacheprovider

check: $(STAMP)
	$(VENV)/bin/ruff check mios services tests scripts
	$(VENV)/bin/ruff format --check mios services tests scripts
	$(VENV)/bin/mypy mios services

bench: $(STAMP)
	$(PY) scripts/bench_loop.py

bench-all: $(STAMP) $(JONGODB)
	$(PY) scripts/bench_loop.py
	$(PY) scripts/bench_skill_cycle.py
	-$(PY) scripts/bench_skills.py
	MIOS_JONGODB=$(abspath $(JONGODB)) $(PY) scripts/bench_memory.py
	$(PY) scripts/bench_interface.py
	-$(PY) scripts/bench_daemon.py
	$(PY) scripts/bench_optimizers.py
	-$(PY) scripts/bench_learning.py

proto: $(STAMP)
	$(PY) -m mios.interface.protogen

clean:
	rm -rf $(VENV) .tools build *.egg-info
