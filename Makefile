# Set-up and the two things people run: the main job and the tests.
# Everything installs into ./.venv on first use (ROS 2 Jazzy from PyPI wheels, no ROS install).
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out
export PYTHONUNBUFFERED := 1

.PHONY: handshake demo report test lint bench install clean

$(VENV)/.deps: setup.py requirements-test.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "ros-jazzy-rclpy[fastrtps]" ros-jazzy-common-interfaces
	$(PY) -m pip install -q -r requirements-test.txt
	$(PY) -m pip install -q .
	touch $@

# Reinstall the package itself (non-editable: editable installs skip data_files).
install: $(VENV)/.deps
	$(PY) -m pip install -q --no-deps --force-reinstall .

# Main job: the whole node graph, headless, on the bundled model against the simulated plant.
handshake: install
	$(VENV)/bin/bip-ros handshake --duration 15 --out $(OUT)/handshake

# The paper's experiment in simulation (figures + report.md).
report: install
	$(VENV)/bin/bip-ros report --out $(OUT)/report

# Train and evaluate on a small synthetic data set the project generates itself.
demo: install
	$(VENV)/bin/bip-ros demo-data --out $(OUT)/demo-data
	$(VENV)/bin/bip-ros train $(OUT)/demo-data/train --observed-columns 0:2 --n-basis 10 --out $(OUT)/demo-model.npz
	$(VENV)/bin/bip-ros evaluate --model $(OUT)/demo-model.npz $(OUT)/demo-data/test --json $(OUT)/demo-eval.json

test: install
	$(PY) -m pytest -q test

# The import contracts (.importlinter) and the lint rules (ruff.toml); also run by `make test`.
lint: $(VENV)/.deps
	$(VENV)/bin/lint-imports --no-cache
	$(VENV)/bin/ruff check --no-cache .

bench: install
	$(PY) bench/filter_speed.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info
