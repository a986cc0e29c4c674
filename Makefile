# Pushbroom stereo: geometry, POV-Ray rendering, validation.
# Style: https://clarkgrubb.com/makefile-style-guide (strict shell, self-documenting help).
SHELL := bash
.SHELLFLAGS := -eu -o pipefail -c
.DELETE_ON_ERROR:
.DEFAULT_GOAL := help
MAKEFLAGS += --warn-undefined-variables --no-builtin-rules

PYTHON_SYS ?= python3
VENV := .venv
PY := $(VENV)/bin/python
OUT ?= out
# Figure 4 (6 DOF, 5 DOF), the four Table 1 special cases and the crossed-slits pair.
SCENARIO_NAMES := fig4a fig4b concentric polycentric parallel vvp4dof xslits
SCENARIOS := $(SCENARIO_NAMES:%=scenes/scenarios/%.toml)
# The stereo pairs: the seven above, and Fig. 4's two with the room's multiscale surfaces.
STEREO_SCENARIOS := $(SCENARIOS) scenes/scenarios/stereo/fig4a-multiscale.toml scenes/scenarios/stereo/fig4b-multiscale.toml
PYTEST_ARGS ?=
# make dataset: where, how many pairs, what size (docs/dataset.md).
DATASET ?= $(OUT)/dataset
COUNT ?= 24
SIZE ?= 320x192

.PHONY: help setup povray render validate stereo satellite dataset lint test bench update-golden clean

help: ## Show this help
	@if [ -t 1 ]; then on=$$'\033[36m'; off=$$'\033[0m'; else on=; off=; fi; \
	awk -v on="$$on" -v off="$$off" 'BEGIN {FS = ":.*## "} /^[a-zA-Z_-]+:.*## / {printf "  %s%-14s%s %s\n", on, $$1, off, $$2}' $(MAKEFILE_LIST)

$(VENV)/.installed: pyproject.toml
	$(PYTHON_SYS) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

povray: ## Install POV-Ray, its examples and bubblewrap (the sandbox) with apt-get when missing (root only)
	@missing=; command -v povray >/dev/null 2>&1 || missing="povray povray-includes"; \
	command -v bwrap >/dev/null 2>&1 || missing="$$missing bubblewrap"; \
	[ -d /usr/share/doc/povray/examples ] || missing="$$missing povray-examples"; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ]; then \
	  echo "missing:$$missing: installing the Debian packages"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	elif command -v povray >/dev/null 2>&1; then \
	  echo "warning: foreign scenes and the example scenarios need:  sudo apt-get install -y$$missing" >&2; \
	else \
	  echo "POV-Ray is missing. Install it with:  sudo apt-get install -y $$missing" >&2; exit 1; \
	fi

setup: $(VENV)/.installed povray ## Create .venv, install the project into it, install POV-Ray

render: setup ## Render the shipped scenarios into out/ (skips what is already rendered)
	$(PY) -m render $(SCENARIOS) --out $(OUT)

validate: setup ## Render what is missing, validate, write out/figures, out/report.{json,md}
	$(PY) -m validate $(SCENARIOS) --out $(OUT)

stereo: setup ## Render what is missing, then score every matcher on the shipped pairs and the multiscale Fig. 4 pairs: out/stereo.{json,md} (docs/stereo.md)
	$(PY) -m render $(STEREO_SCENARIOS) --out $(OUT)
	$(PY) -m stereo evaluate $(STEREO_SCENARIOS) --out $(OUT)

satellite: setup ## Render and validate the satellite pair over terrain, export it as GeoTIFFs with RPCs checked by GDAL: out/satellite-export/ (docs/export.md)
	$(PY) -m validate scenes/scenarios/satellite.toml --out $(OUT)/satellite-run
	$(PY) -m export geotiff $(OUT)/satellite-run/satellite --out $(OUT)/satellite-export

dataset: setup ## Generate COUNT validated pairs into DATASET on a local Dask cluster (resumes)
	$(PY) -m dataset generate --count $(COUNT) --out $(DATASET) --size $(SIZE)

# The project's own files: in a git checkout the tracked ones, so that a user's matcher or scenario
# module beside them (docs/stereo.md: importable from the working directory) is not held to its style.
LINT_FILES = $$(git ls-files '*.py' 2>/dev/null | grep . || echo .)
lint: setup ## ruff: lint and format check of the project's files (pyproject.toml, [tool.ruff]; tracked ones in a git checkout)
	$(VENV)/bin/ruff check $(LINT_FILES)
	$(VENV)/bin/ruff format --check $(LINT_FILES)

# Six pytest-xdist workers on the machine's two cores: each POV-Ray run leaves its worker idle
# for ~0.7 s of start and stop, which the others fill (docs/bench.md, "CI time, eighth round":
# 4, 6 and 8 workers). A work unit is a test alone when it needs no fixture wider than a test
# but the cheap or shared ones of tests/conftest.py's ANYWHERE, else its file (its module
# fixtures made once) or a group of files sharing a session fixture (GROUPS); the longest units
# first (FIRST; no reordering by test count); the session's renders are shared
# (tests/fixtures_render.py).
TEST_WORKERS ?= 6
test: setup lint ## Lint (ruff), then run the test suite on TEST_WORKERS processes (renders small scenes with the real POV-Ray)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder --durations=15 $(PYTEST_ARGS)

bench: setup ## Benchmarks against POV-Ray's own limits: writes out/bench.{json,md} (docs/bench.md)
	$(PY) -m benchmarks --out $(OUT)

update-golden: setup ## Regenerate the committed golden figures and numbers (see README)
	$(PY) -m validate.golden --update

clean: ## Remove out/ (renders, figures, report)
	rm -rf $(OUT)
