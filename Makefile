# Quick start:  make demo   (set up .venv, run the main job on bundled data)
#               make test   (set up .venv, run the whole test suite)
#               make docs   (set up .venv, build the documentation site into out/site/)
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
SG := $(VENV)/bin/stressgrid
OUT ?= out/demo
BED := data/lammps_bed
BED_IN := $(BED)/particles.csv --contacts $(BED)/contacts.csv --walls $(BED)/walls.csv
export VTK_DEFAULT_OPENGL_WINDOW := vtkEGLRenderWindow
export MPLBACKEND := Agg

.PHONY: demo demo-refdem test test-fast docs gallery bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[all]"
	touch $@

LIG_IN = data/liggghts_bed/bed.atoms.dump data/liggghts_bed/bed.pairs.dump data/liggghts_bed/bed.walls.dump

demo: $(VENV)/.installed
	mkdir -p $(OUT)
	$(SG) info $(BED_IN)
	$(SG) compare-formulas $(BED_IN)
	$(SG) compare-formulas $(BED_IN) --json -o $(OUT)/compare.json --force
	$(SG) grid $(BED_IN) --shape 3x3x4 --formula bagi -o $(OUT)/bagi_3x3x4.vti --force
	$(SG) plot $(BED_IN) --shape 5x5x6 --component zz --slice y -o $(OUT)/sigma_zz_y_slice.png --force
	$(SG) sweep $(BED_IN) --shapes 1x1x1,3x3x3,5x5x5 --plot $(OUT)/sweep.png --force
	$(SG) compare-formulas $(LIG_IN) --format liggghts --script data/liggghts_bed/in.bed
	@echo "demo outputs in $(OUT)/"

demo-refdem: $(VENV)/.installed
	$(VENV)/bin/refdem run examples/small_bed.toml --force
	$(SG) compare-formulas out/small_bed/final.h5

gallery: $(VENV)/.installed   # redraw docs/figures/gallery from examples/gallery/*.py
	for f in examples/gallery/*.py; do $(PY) $$f docs/figures/gallery || exit 1; done

test: $(VENV)/.installed
	$(PY) -m pytest

docs: $(VENV)/.installed   # the documentation site into out/site/ (every warning an error)
	mkdir -p out
	$(VENV)/bin/mkdocs build --strict 2> out/mkdocs.log || (grep -v '^INFO' out/mkdocs.log; exit 1)
	@echo "docs in out/site/index.html"

test-fast: $(VENV)/.installed   # a contributor's quick subset: no slow or MPI tests
	$(PY) -m pytest -m "not slow and not mpi"

bench: $(VENV)/.installed
	NUMBA_NUM_THREADS=1 $(PY) bench/bench_grid_stress.py
	$(PY) bench/bench_read_dump.py
	$(PY) bench/bench_refdem.py --liggghts --scaling

clean:
	rm -rf $(OUT) .pytest_cache
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete   # numba caches
