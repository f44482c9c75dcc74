# make run   — set up if needed, open the GUI on the bundled demo session
# make test  — set up if needed, lint and run the whole suite headless
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup run test lint screenshot bench figures clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	@if [ "$$(uname)" = "Linux" ] && [ -z "$$DISPLAY" ] && [ -z "$$WAYLAND_DISPLAY" ] \
	    && [ -z "$$QT_QPA_PLATFORM" ]; then \
	  echo "make run: no display found (DISPLAY and WAYLAND_DISPLAY are unset)."; \
	  echo "  On a desktop, run it from a graphical terminal."; \
	  echo "  On a headless machine: xvfb-run -a make run"; \
	  echo "  Or save a picture of the window: make screenshot  (writes docs/screenshot.png)"; \
	  exit 2; \
	fi
	$(BIN)/coartic gui

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports

test: lint
	QT_QPA_PLATFORM=offscreen $(BIN)/python -m pytest -q

screenshot: $(STAMP)
	QT_QPA_PLATFORM=offscreen $(BIN)/coartic gui --screenshot docs/screenshot.png

figures: $(STAMP)
	$(BIN)/coartic figures --out docs/figures

bench: $(STAMP)
	$(BIN)/python bench/model_scaling.py
	$(BIN)/python bench/fit.py
	QT_QPA_PLATFORM=offscreen $(BIN)/python bench/gui_latency.py --lanes
	$(BIN)/python bench/kinematics.py
	QT_QPA_PLATFORM=offscreen $(BIN)/python bench/gui_soak.py
	$(BIN)/python bench/long_csv.py
	$(BIN)/python bench/generalise.py
	$(BIN)/python bench/learning_curve.py
	$(BIN)/python bench/long_fit.py
	$(BIN)/python bench/corpus_scale.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
