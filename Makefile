# ssme-detect: every target sets up its own virtual environment on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
BASE   := $(VENV)/.installed-base
FULL   := $(VENV)/.installed-test

.PHONY: demo test test-fast lint typecheck docs bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(BASE): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(FULL): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(BASE)

MONITOR := demo-output/monitor

demo: $(BASE)
	$(BIN)/ssme-detect demo --out demo-output --json demo-output/demo.json
	@echo "--- the monitor: the paper's two test faults replayed as a fleet of two engines"
	mkdir -p $(MONITOR) && rm -f $(MONITOR)/events.jsonl
	$(BIN)/ssme-detect simulate --profile paper --duration 18 --fault opov-stuck:47.5 --seed 1000 --out $(MONITOR)/opov-stuck.csv --quiet
	$(BIN)/ssme-detect simulate --profile paper --duration 18 --fault fpov-stuck:55 --seed 1000 --out $(MONITOR)/fpov-stuck.csv --quiet
	$(BIN)/ssme-detect monitor --replay $(MONITOR)/opov-stuck.csv --replay $(MONITOR)/fpov-stuck.csv --profile paper --events $(MONITOR)/events.jsonl

lint: $(FULL)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts

typecheck: $(FULL)
	$(BIN)/mypy src

docs: $(FULL)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir build/site

test: lint typecheck docs
	$(BIN)/python -m pytest

test-fast: lint typecheck
	$(BIN)/python -m pytest -m "not slow"

bench: $(FULL)
	mkdir -p build/bench
	$(BIN)/python benchmarks/engine_speed.py --json build/bench/engine_speed.json
	$(BIN)/python benchmarks/detect_speed.py --json build/bench/detect_speed.json
	$(BIN)/python benchmarks/classify_speed.py --json build/bench/classify_speed.json
	$(BIN)/python benchmarks/monitor_latency.py --json build/bench/monitor_latency.json
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	$(BIN)/python benchmarks/gap_speed.py --json build/bench/gap_speed.json

clean:
	rm -rf $(VENV) build demo-output .pytest_cache .mypy_cache .ruff_cache
