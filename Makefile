# v2c: `make demo` runs the whole loop, `make test` runs the test suite. Both create or reuse .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PKGS := v2c_common robot_description v2c_sim v2c_translator v2c_vision v2c_executor v2c_bringup
STAMP_REQ := $(VENV)/.requirements.stamp
STAMP_PKG := $(VENV)/.packages.stamp
SETUP_FILES := $(foreach p,$(PKGS),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml) $(wildcard */ros_exec/*)
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: setup demo test lint bench reproduce-translator colcon clean-venv

setup: $(STAMP_PKG)

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP_REQ): requirements.txt | $(PY)
	$(PY) -m pip install -q -r requirements.txt
	touch $@

# Editable installs, so code changes need no reinstall. `compat` mode puts each package folder on
# sys.path, so the regular package wins over the same-named outer folder when Python runs from the
# repo root (the default finder-based mode loses to that namespace package). Editable installs skip setup.py's
# data_files, so the ament index entries (marker, package.xml, lib/<pkg>/ hand-offs) are linked
# into the venv prefix here: `ros2 run`-style lookup then works with AMENT_PREFIX_PATH=.venv.
# (A plain `pip install ./<pkg>` installs the same files through data_files.)
$(STAMP_PKG): $(STAMP_REQ) $(SETUP_FILES)
	$(PY) -m pip install -q --no-deps --no-build-isolation --config-settings editable_mode=compat $(foreach p,$(PKGS),-e ./$(p))
	mkdir -p $(VENV)/share/ament_index/resource_index/packages
	for p in $(PKGS); do \
	  ln -sfn $(CURDIR)/$$p/resource/$$p $(VENV)/share/ament_index/resource_index/packages/$$p; \
	  mkdir -p $(VENV)/share/$$p && ln -sfn $(CURDIR)/$$p/package.xml $(VENV)/share/$$p/package.xml; \
	  if [ -d $$p/ros_exec ]; then ln -sfn $(CURDIR)/$$p/ros_exec $(VENV)/lib/$$p; fi; \
	done
	touch $@

demo: setup
	$(VENV)/bin/v2c-demo $(DEMO_ARGS)

test: setup
	$(PY) -m pytest $(PYTEST_ARGS)

lint: setup
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

bench: setup
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

# Retrain models/translator from its config.json and compare (hours: see the script's header).
reproduce-translator: setup
	models/translator/reproduce.sh $(REPRODUCE_DIR)

colcon: setup
	$(VENV)/bin/colcon build --base-paths . --build-base /tmp/v2c-colcon/build --install-base /tmp/v2c-colcon/install

clean-venv:
	rm -rf $(VENV)
