# sphsim — every target creates .venv and installs into it on a fresh clone.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: run test bench validate docs clean

# --no-compile: no bytecode for every module of every dependency at install (half the
# install's time here); Python writes it for the modules a run imports, as it imports them
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --prefer-binary --no-compile -e '.[test,mpi,mesh]'
	touch $(STAMP)

# the flagship: lid-driven cavity, Re = 100, nx = 50 (about 20 s here), centrelines vs Ghia
run: $(STAMP)
	$(VENV)/bin/sphsim validate cavity --re 100 --nx 50 --out $(OUT)/cavity_re100 --overwrite

# one pytest worker a core (pytest-xdist), a test file to a worker: the suite's time is
# mostly Numba compiling, one core a process; module fixtures run once
test: $(STAMP)
	$(PY) -m pytest -q --numprocesses auto --dist loadfile

bench: $(STAMP)
	$(PY) benchmarks/run.py

# VALIDATE_FLAGS=--reuse scores the complete runs already in validation/ instead of rerunning
VALIDATE_FLAGS ?=
validate: $(STAMP)
	$(VENV)/bin/sphsim validate all --out validation --with examples/*.toml $(VALIDATE_FLAGS)

# the documentation site, warnings as errors: docs/ -> site/ (open site/index.html)
DOCSTAMP := $(VENV)/.installed-docs

$(DOCSTAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --prefer-binary -e '.[docs]'
	touch $(DOCSTAMP)

docs: $(DOCSTAMP)
	$(VENV)/bin/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache site

# sphsim against PySPH 1.0b2 on the cavity (first run installs PySPH into benchmarks/pysph-env)
.PHONY: bench-pysph
bench-pysph: $(STAMP)
	nice $(PY) benchmarks/vs_pysph.py
	nice $(PY) benchmarks/vs_pysph_time_to_solution.py

# sphsim against SPlisHSPlasH 2.19 on the 3D dam break (first run installs the pysplishsplash
# wheel into benchmarks/splash-env)
.PHONY: bench-splash
bench-splash: $(STAMP)
	nice $(PY) benchmarks/vs_splishsplash.py
