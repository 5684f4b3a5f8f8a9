# Two commands for a new user (README "Quick start"):  make run   and   make test
# Both create .venv first if needed; the second time the venv step is a stamp-file check (no pip call).
# make test-fast: the tests that need no DDS, no browser and no colcon.

PYTHON  ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
# The stamp's name carries a hash of everything the venv is built from: edit one and the venv is refreshed.
VENV_HASH := $(shell cat requirements.txt setup.py setup.cfg | sha256sum | cut -c1-16)
STAMP   := $(VENV)/.installed-$(VENV_HASH)
LINT_PATHS := $(wildcard thermal_attitude test bench docs)

.PHONY: venv run test test-fast lint system-deps
.DEFAULT_GOAL := run

venv: $(STAMP)

$(STAMP):
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11) and "thermal_attitude needs Python 3.11, got " + sys.version.split()[0])'
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -U pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	rm -f $(VENV)/.installed-*
	touch $@

# The main job: the boom preset, a sunrise at t = 0, 600 s of sim time; prints a summary and where the outputs are.
run: $(STAMP)
	$(BIN)/python -m thermal_attitude.cli.demo

# Debian packages the tests use: chromium (the web-viewer test) and mesa-vulkan-drivers (a headless
# native Rerun viewer). Installed with apt-get when missing and running as root; otherwise say what to install.
SYSTEM_DEPS := chromium mesa-vulkan-drivers
system-deps:
	@missing="$$(for p in $(SYSTEM_DEPS); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done)"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing $$missing (apt-get)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else echo "warning: install $$missing (apt-get) for the browser and viewer tests" >&2; fi; \
	fi

# pytest with one BLAS thread per process, on one pytest-xdist worker per core; the 15 slowest tests are listed at
# the end. The DDS and browser tests are one group (test/conftest.py): they run one at a time, on one worker,
# while the other workers take the rest (nodes of two tests at once would share one ROS domain).
PYTEST := OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q --durations=15 -n auto --dist loadgroup
# The fast tier: no test that starts nodes (ros), drives chromium (browser) or takes long (slow, incl. colcon).
FAST_MARKERS := not ros and not browser and not slow

# Lint, then the whole test suite.
test: lint system-deps
	$(PYTEST)

# Lint, then the fast tier.
test-fast: lint
	$(PYTEST) -m "$(FAST_MARKERS)"

# ruff, and the import-direction contracts of pyproject.toml ([tool.importlinter]).
lint: $(STAMP)
	$(BIN)/ruff check $(LINT_PATHS)
	$(BIN)/lint-imports --no-cache
