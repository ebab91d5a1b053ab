# Metric Pseudo-Mesh: set-up, demo, tests, benchmarks, extension build.
# `make demo` and `make test` create .venv on first use (Python 3.11 required: bpy 5.0.1 pins it).
PYTHON ?= python3.11
BPY ?= 5.0.1
# another bpy (e.g. `make test BPY=4.2.0`) gets its own venv, so .venv keeps the pinned one
VENV := $(if $(filter 5.0.1,$(BPY)),.venv,.venv-bpy$(BPY))
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache
# Blender's own Python, as near as a machine without Blender gets: a venv with nothing but bpy
# (which brings exactly what Blender bundles). The extension tests install the zip there. Cached
# outside the clone, so fresh clones (and CI) reuse it.
BLENDER_PYTHON_DIR ?= $(HOME)/.cache/metric-pseudomesh/blender-python-$(BPY)
export MPM_BLENDER_PYTHON := $(BLENDER_PYTHON_DIR)/bin/python
BLENDER_STAMP := $(BLENDER_PYTHON_DIR)/.installed

.PHONY: venv blender-python demo lint test bench extension clean

$(STAMP): requirements.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; Metric Pseudo-Mesh needs Python 3.11 (bpy $(BPY) requires it). Set PYTHON=/path/to/python3.11." >&2; exit 2; }
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' || { echo "error: $(PYTHON) is Python $$($(PYTHON) -c 'import platform; print(platform.python_version())'); Metric Pseudo-Mesh needs Python 3.11 (bpy $(BPY) requires it). Set PYTHON=/path/to/python3.11." >&2; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	grep -v "^bpy==" requirements.txt > $(VENV)/requirements.txt
	$(PY) -m pip install -q -r $(VENV)/requirements.txt "bpy==$(BPY)"
	# MMG and Gmsh for the figures (mmgpy declares numpy>=2, but works with the numpy 1.26 bpy
	# pins; gmsh has no dependencies, --no-deps keeps it that way)
	$(PY) -m pip install -q --no-deps "mmgpy==0.17.1" "gmsh==4.15.2"
	@touch $(STAMP)

venv: $(STAMP)

$(BLENDER_STAMP):
	rm -rf $(BLENDER_PYTHON_DIR)
	$(PYTHON) -m venv $(BLENDER_PYTHON_DIR)
	$(BLENDER_PYTHON_DIR)/bin/python -m pip install -q "bpy==$(BPY)"
	@touch $(BLENDER_STAMP)

blender-python: $(BLENDER_STAMP)

demo: $(STAMP)
	$(PY) scripts/demo.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: $(STAMP) $(BLENDER_STAMP)
	$(PY) -m pytest -q --durations=15 tests

bench: $(STAMP) $(BLENDER_STAMP)
	@for f in scripts/bench_*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

extension: $(STAMP)
	$(PY) scripts/build_extension.py

clean:
	rm -rf out dist .numba_cache .pytest_cache .venv-bpy*

# The paper's Figs. 5-13 at default resolution (PNG, .blend, .json in out/figures; PNGs and the
# contact sheet copied to docs/figures). The venv has mmgpy and gmsh for the adapted-mesh panels (see above).
.PHONY: figures
figures: $(STAMP)
	$(PY) scripts/render_figures.py --figure all --out out/figures
	mkdir -p docs/figures
	cp out/figures/fig*.png out/figures/hero.png out/figures/eq11_eq12.png out/figures/contact_sheet.png docs/figures/
