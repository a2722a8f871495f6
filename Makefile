# vibrissa: set up, generate, build, test, reproduce.
#
#   make run              set up .venv, install, reproduce the paper into $(OUT)/
#   make test             set up .venv, install, run the default test suite
#   make test-slow        the slow checks (full horizons, convergence studies)
#   make generate         regenerate generated/ (and the tables in docs/) from model/ + codegen/
#   make check-generated  fail if generated/ differs from what model/ + codegen/ produce
#   make bench            run the benchmarks

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out
SOURCES := $(shell find src model codegen csrc generated -type f -not -name '*.pyc' -not -name '*.so' 2>/dev/null) setup.py pyproject.toml

.PHONY: run test test-slow generate check-generated bench install clean

$(VENV)/.deps: requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.lock
	touch $@

# Non-editable install: the extension is compiled from generated/ + csrc/. The Python
# copies in build/lib.* are removed first, so that a renamed or deleted module does not
# linger in the wheel (the compiled extension there is kept: it is rebuilt when stale).
$(VENV)/.installed: $(VENV)/.deps $(SOURCES)
	find build -path 'build/lib.*' -name '*.py' -delete 2>/dev/null || true
	$(PY) -m pip install --quiet --no-deps --no-build-isolation --force-reinstall .
	touch $@

install: $(VENV)/.installed

run: $(VENV)/.installed
	$(VENV)/bin/vibrissa reproduce --out $(OUT)

test: $(VENV)/.installed
	$(PY) -m pytest -q

test-slow: $(VENV)/.installed
	$(PY) -m pytest -q -m slow

# Code generation runs from the source tree (a staging folder of symlinks that maps the
# folders into the package vibrissa, as the build backend does), so that it never needs
# the extension it is about to regenerate.
STAGE := build/stage
define stage
	rm -rf $(STAGE) && mkdir -p $(STAGE)/vibrissa
	ln -s $(CURDIR)/src/vibrissa/*.py $(STAGE)/vibrissa/
	for d in $(CURDIR)/src/vibrissa/*/; do ln -s $$d $(STAGE)/vibrissa/; done
	ln -s $(CURDIR)/model $(STAGE)/vibrissa/model
	ln -s $(CURDIR)/codegen $(STAGE)/vibrissa/codegen
endef

generate: $(VENV)/.deps
	$(stage)
	PYTHONPATH=$(STAGE) $(PY) -m vibrissa.codegen generate generated --docs docs
	rm -rf build/lib* build/temp* *.egg-info
	$(PY) -m pip install --quiet --no-deps --no-build-isolation --force-reinstall .
	touch $(VENV)/.installed

check-generated: $(VENV)/.deps
	$(stage)
	PYTHONPATH=$(STAGE) $(PY) -m vibrissa.codegen check generated --docs docs

bench: $(VENV)/.installed
	$(PY) benchmarks/bench_simulate.py

clean:
	rm -rf build *.egg-info $(VENV) $(OUT)
