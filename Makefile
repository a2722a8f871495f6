# vibrissa: set up, generate, build, test, reproduce.
#
#   make run              set up .venv, install, reproduce the paper into $(OUT)/
#   make test             set up .venv, install, run the default test suite
#   make test-slow        the slow checks (full horizons, convergence studies)
#   make generate         regenerate generated/ (and the tables in docs/) from model/ + codegen/
#   make check-generated  fail if generated/ differs from what model/ + codegen/ produce
#   make bench            run the benchmarks
#   make sanitize         the extension under ASan + UBSan, with the tests that exercise it
#   make docs             the docs site into docs/_build/html (offline, warnings are errors)
#   make docs-screenshot  headless Chromium screenshots of the front page and the tutorial

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out
SOURCES := $(shell find src model codegen csrc generated -type f -not -name '*.pyc' -not -name '*.so' 2>/dev/null) setup.py pyproject.toml

.PHONY: run test test-slow generate check-generated bench install clean sanitize docs docs-screenshot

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

# AddressSanitizer + UndefinedBehaviorSanitizer (gcc): the extension is compiled with
# -fsanitize=address,undefined -fno-omit-frame-pointer (UB is fatal: -fno-sanitize-recover)
# into $(SAN)/ (not the venv's install, which stays as it is), the Python sources are
# staged beside it as in `make generate`, and the tests that call into the extension run
# against that stage (PYTHONPATH). The interpreter is not built with ASan, so the ASan
# runtime is preloaded (LD_PRELOAD of gcc's libasan; libubsan comes in as the extension's
# dependency), and libstdc++ with it: ASan intercepts C++ exceptions, and without the real
# __cxa_throw at start-up a C++ module loaded later (matplotlib's ft2font) aborts in the
# interceptor. Leak detection is off: the interpreter's own allocations, still held at
# exit, would drown out the report. Any report stops the run with a non-zero status.
SAN       := build/sanitize
SAN_FLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined -g
SAN_TESTS ?= tests/test_integrator.py tests/test_simulate.py tests/test_step_control.py \
             tests/test_validation.py tests/test_properties.py tests/test_metrics.py \
             tests/test_automaton.py tests/test_options.py tests/test_sweep.py tests/test_agreement.py \
             tests/test_hysteresis.py tests/test_noise.py tests/test_agreement_elastic.py \
             tests/test_interrupt.py tests/test_slide.py tests/test_tube_chart.py tests/test_radau_stages.py
SAN_ENV   := ASAN_OPTIONS=detect_leaks=0:abort_on_error=0:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1 \
             UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
             LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libstdc++.so)" \
             PYTHONPATH=$(SAN)/stage

sanitize: $(VENV)/.deps
	rm -rf $(SAN) && mkdir -p $(SAN)/stage/vibrissa
	CC=gcc CFLAGS="$(SAN_FLAGS)" LDFLAGS="$(SAN_FLAGS)" \
	    $(PY) setup.py --quiet build_ext --build-lib $(SAN)/lib --build-temp $(SAN)/temp
	ln -s $(CURDIR)/src/vibrissa/*.py $(SAN)/stage/vibrissa/
	for d in $(CURDIR)/src/vibrissa/*/; do ln -s $$d $(SAN)/stage/vibrissa/; done
	ln -s $(CURDIR)/model $(SAN)/stage/vibrissa/model
	ln -s $(CURDIR)/codegen $(SAN)/stage/vibrissa/codegen
	cp $(SAN)/lib/vibrissa/_core*.so $(SAN)/stage/vibrissa/
	$(SAN_ENV) $(PY) -c "import vibrissa._core as c; assert c.__file__.startswith('$(CURDIR)/$(SAN)/'), c.__file__; print('sanitized extension:', c.__file__)"
	$(SAN_ENV) $(PY) -m pytest -q -p no:cacheprovider $(SAN_TESTS)
# The docs toolchain (exact versions in requirements-docs.lock) goes into the same .venv,
# only for this target, so that the test install does not grow.
$(VENV)/.docs-deps: $(VENV)/.deps requirements-docs.lock
	$(PY) -m pip install --quiet -r requirements-docs.lock
	touch $@

# From scratch every time: the tutorial (docs/tutorial_src) is executed during the build.
docs: $(VENV)/.installed $(VENV)/.docs-deps
	rm -rf docs/_build docs/tutorial docs/_generated
	$(VENV)/bin/sphinx-build -W --keep-going -E -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

SHOTS := docs/_build/screenshots
CHROMIUM_FLAGS := --headless --no-sandbox --disable-gpu --disable-background-networking \
	--disable-component-update --disable-sync --no-first-run --hide-scrollbars --window-size=1280,1600

docs-screenshot: docs
	command -v chromium >/dev/null 2>&1 || (apt-get update && apt-get install -y chromium)
	mkdir -p $(SHOTS)
	chromium $(CHROMIUM_FLAGS) --screenshot=$(CURDIR)/$(SHOTS)/index.png \
		file://$(CURDIR)/docs/_build/html/index.html 2>/dev/null
	chromium $(CHROMIUM_FLAGS) --screenshot=$(CURDIR)/$(SHOTS)/tutorial.png \
		file://$(CURDIR)/docs/_build/html/tutorial/plot_tutorial.html 2>/dev/null
	$(PY) docs/check_screenshots.py $(SHOTS)/index.png $(SHOTS)/tutorial.png

clean:
	rm -rf build *.egg-info $(VENV) $(OUT) docs/_build docs/tutorial docs/_generated
