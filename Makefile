# formflight: `make run` (environment, install, reproduce the paper into out/) and `make test`.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
JIT_STAMP := $(VENV)/.jit-warmed
DOCS_STAMP := $(VENV)/.docs-installed
DEV_STAMP := $(VENV)/.dev-installed

.PHONY: install test run reproduce bench lint docs clean clean-cache

# --no-build-isolation: the ahead-of-time kernel (setup.py, formflight.sim.loader) is built by the
# environment's own numba, the one whose JIT the tests compare it with bit for bit. The extras a
# reproduction needs only (`all`); the test tools come with `make test` ($(DEV_STAMP)).
# --no-compile: pip byte-compiles every module of every package it installs (17 of the 26 s its
# installs take here); Python compiles the few a run imports at their first import instead, and
# writes them: make's commands write bytecode even where PYTHONDONTWRITEBYTECODE says not to (as on
# this project's machines), else every process would compile numba, numpy, pandas and matplotlib
# from source again (1.2 s for numba alone, against 0.3 s from its bytecode).
# The environment is made without pip (ensurepip's own install of it takes 4 s) and this Python's
# pip installs the latest into it; where this Python has no pip (or one older than 22.3, without
# --python), ensurepip's.
unexport PYTHONDONTWRITEBYTECODE
# The requirements of the groups named, read from pyproject.toml: `core` the package's own dependencies,
# any other name an extra's (an extra alone: reinstalling the package would rebuild the kernel).
requirements = $(PY) -c "import sys, tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; \
	print('\n'.join(r for g in sys.argv[1:] for r in (p['dependencies'] if g == 'core' else p['optional-dependencies'][g])))" $(1)
BASE_PACKAGES := pip 'setuptools>=77' 'numba>=0.59' 'numpy>=1.26'
# The kernel's build needs numba and numpy only, the bootstrap's: the other dependencies install
# meanwhile, by a second pip that may not change those two (constraints.txt), or, where that one
# fails, after the build without that constraint.
$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv --without-pip $(VENV)
	$(PYTHON) -m pip --python $(PY) install -q --no-compile --upgrade $(BASE_PACKAGES) 2> $(VENV)/bootstrap.log || \
		($(PY) -m ensurepip > /dev/null && $(PY) -m pip install -q --no-compile --upgrade $(BASE_PACKAGES)) || \
		(echo "$(PYTHON)'s pip, then ensurepip's, failed; the first said:" >&2; cat $(VENV)/bootstrap.log >&2; exit 1)
	$(call requirements,core all) > $(VENV)/requirements.txt
	$(PY) -c "from importlib.metadata import version; print('\n'.join(f'{p}=={version(p)}' for p in ('numpy', 'numba')))" \
		> $(VENV)/constraints.txt
	($(PY) -m pip install -q --no-compile -r $(VENV)/requirements.txt -c $(VENV)/constraints.txt > $(VENV)/deps.log 2>&1; \
		echo $$? > $(VENV)/deps.status) & \
	$(PY) -m pip install -q --no-compile --no-build-isolation --no-deps -e .; built=$$?; wait; \
		test $$built = 0 && { test "$$(cat $(VENV)/deps.status)" = 0 || \
			$(PY) -m pip install -q --no-compile -r $(VENV)/requirements.txt; }
	touch $(STAMP)

$(DEV_STAMP): pyproject.toml | $(STAMP)
	$(call requirements,dev) > $(VENV)/dev-requirements.txt
	$(PY) -m pip install -q --no-compile -r $(VENV)/dev-requirements.txt
	touch $(DEV_STAMP)

# the tests compare the ahead-of-time kernel with numba's JIT bit for bit: fill numba's cache once
# (a reproduction runs on the ahead-of-time kernel and does not wait for it)
$(JIT_STAMP): $(STAMP)
	$(VENV)/bin/formflight warmup --jit
	touch $(JIT_STAMP)

install: $(STAMP)

test: install $(DEV_STAMP) $(JIT_STAMP)
	$(PY) -m pytest

lint: install $(DEV_STAMP)
	$(VENV)/bin/ruff check src tests $(wildcard benchmarks) docs

$(DOCS_STAMP): pyproject.toml | $(STAMP)
	$(call requirements,docs) > $(VENV)/docs-requirements.txt
	$(PY) -m pip install -q --no-compile -r $(VENV)/docs-requirements.txt
	touch $(DOCS_STAMP)

# the site (mkdocs.yml): README.md as its home page, docs/, the API reference from the docstrings
docs: install $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

run: install
	$(VENV)/bin/formflight reproduce --out out/ --force

reproduce: install
	rm -rf docs/reproduction
	$(VENV)/bin/formflight reproduce --out docs/reproduction --figure-format png --force

bench: install
	$(PY) -m pip install -q 'rotorpy>=3' || echo 'RotorPy not installed: its comparison is skipped'
	test -f .venv-crazyflow/.installed || ($(PYTHON) -m venv .venv-crazyflow && \
		.venv-crazyflow/bin/pip install -q 'crazyflow==0.4.0' && touch .venv-crazyflow/.installed) \
		|| echo 'crazyflow not installed: its comparison is skipped'
	$(PY) benchmarks/run.py --out benchmarks

clean: clean-cache
	rm -rf $(VENV) .venv-crazyflow out build site src/*.egg-info src/formflight/_kernel_aot*

# numba checks a cached function against its own source file only: after editing a module the
# kernel calls into (control/laws.py, model/observers.py, ...), the cached kernel would be stale
clean-cache:
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete
