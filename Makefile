# Neural Hillshade. `make shade` and `make test` do all the set-up on a fresh Debian 12 or 13 machine.
SHELL := /bin/bash
APT_PACKAGES := qgis python3-qgis qgis-providers gdal-bin python3-gdal python3-venv python3-pip python3-setuptools python3-matplotlib python3-pyproj xvfb xauth
VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PLUGIN := neural_hillshade
export PROJ_DATA := /usr/share/proj
export GDAL_PAM_ENABLED := NO
export QT_QPA_PLATFORM := offscreen

DEM ?=
ARGS ?=
CONFIG ?=
STEPS ?=
SEED ?=
MODEL ?=
QGIS ?= 3.40
THREADS ?=

.PHONY: setup test test-qgis shade package models train train-smoke crossval quality bench mutants clean

setup: $(STAMP)

# apt as root, only when a package is missing; then the venv, only when requirements.txt or pyproject.toml
# changed; then the command neural-hillshade into .venv/bin (this tree, editable; its dependencies are above)
$(STAMP): requirements.txt pyproject.toml
	@dpkg -s $(APT_PACKAGES) >/dev/null 2>&1 || { \
	  echo "Installing $(APT_PACKAGES)"; \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $(APT_PACKAGES); }
	test -x $(PYTHON) || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	$(PYTHON) -m pip install -q --disable-pip-version-check \
	  "numpy==$$(/usr/bin/python3 -c 'import numpy; print(numpy.__version__)')" -r requirements.txt
	$(PYTHON) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation --no-warn-script-location -e .
	touch $@

# the analytic model; the networks' graphs rewritten into the faster equivalent (a rewritten file is left as it is)
models: setup
	$(PYTHON) models/build_analytic_model.py
	for network in $(filter-out %.int8.onnx,$(wildcard models/neural_*.onnx)); do $(PYTHON) models/optimise_graph.py $$network || exit 1; done

package: setup
	rm -rf build/$(PLUGIN) dist && mkdir -p build/$(PLUGIN)/models dist
	cp -r relief_shading_plugin/. build/$(PLUGIN)/
	cp metadata.txt build/$(PLUGIN)/
	cp models/*.onnx $(wildcard models/README.md) build/$(PLUGIN)/models/
	find build/$(PLUGIN) -name __pycache__ -prune -exec rm -rf {} +
	cd build && $(abspath $(PYTHON)) -m zipfile -c ../dist/$(PLUGIN).zip $(PLUGIN)
	@echo "wrote dist/$(PLUGIN).zip"
	$(PYTHON) scripts/plugins_xml.py dist/$(PLUGIN).zip $(if $(PLUGINS_URL),--base-url $(PLUGINS_URL))

test: setup package
	$(PYTHON) -m pytest -q

# make shade and make test in a Debian that packages QGIS $(QGIS) (3.40: Debian 13; 3.44: unstable), as root:
# the system is made once with debootstrap, outside the clone, and reused; a clean clone of HEAD runs in it
test-qgis:
	scripts/test_qgis.sh $(QGIS)

shade: setup package
	$(PYTHON) scripts/shade.py $(DEM) -- $(ARGS)

train: setup
	$(PYTHON) -m training.train $(if $(CONFIG),--config $(CONFIG)) $(if $(STEPS),--steps $(STEPS)) $(if $(THREADS),--threads $(THREADS)) \
	  $(if $(SEED),--seed $(SEED)) --out training/runs/interlaken$(SEED)

# cross-validation inside the training region (3 folds), over 3 seeds
crossval: setup
	$(PYTHON) -m training.crossval $(if $(CONFIG),--config $(CONFIG)) $(if $(STEPS),--steps $(STEPS)) --seeds 1 2 3

# the quality figures of a model with the defaults (the yardstick strip from four DEMs, crisp to soft, network
# beside gdaldem -multidirectional; contrast; sheets)
quality: setup
	PYTHONPATH=.:scripts $(PYTHON) scripts/quality.py $(MODEL)

train-smoke: setup
	$(PYTHON) -m training.train --smoke --out out/train-smoke

bench: setup package
	$(PYTHON) scripts/bench.py
	$(PYTHON) scripts/bench_views.py
	$(PYTHON) scripts/bench_live_view.py

# mutation testing (mutmut, configured in pyproject.toml) of the core's modules named in MUTATE and the command
# line's in MUTATE_CLI, one at a time and niced (2 shared cores), each with the fast tests that reach it;
# `mutmut results` and `mutmut show NAME` tell the survivors afterwards
MUTMUT := $(VENV)/bin/mutmut
MUTATE ?= normalise tiling rotation sampling tone water
MUTATE_CLI ?= cluster cog tiff
mutants: setup
	test -x $(MUTMUT) || $(PYTHON) -m pip install -q --disable-pip-version-check \
	  "numpy==$$(/usr/bin/python3 -c 'import numpy; print(numpy.__version__)')" mutmut==3.10.0
	rm -rf mutants
	for module in $(addprefix relief_shading_plugin.core.,$(MUTATE)) $(addprefix neural_hillshade_cli.,$(MUTATE_CLI)); do \
	  NEURAL_HILLSHADE_SHARED=$(abspath ..)/shared nice $(MUTMUT) run "$$module.*" || exit 1; \
	done
	$(MUTMUT) results

clean:
	rm -rf build dist out .qgis-settings mutants
