# Two set-up commands: `make run` and `make test`. Both are idempotent.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
DEBS   := libusb-1.0-0 libvulkan1 mesa-vulkan-drivers libegl1 libgl1 libgomp1
# Headless Chromium and its WebDriver: the browser tests of the HTML reports.
TEST_DEBS := chromium chromium-driver
# Set OPEN3D_EXTRA=cuda to install the full `open3d` build (CUDA) instead of `open3d-cpu`.
OPEN3D_EXTRA ?= cpu
STAMP  := $(VENV)/.installed-$(OPEN3D_EXTRA)

.PHONY: run test bench fuzz lint system-deps test-deps debs setup clean

run: setup
	$(VENV)/bin/pointshape run pipelines/wine_bottle.yaml --out outputs/wine_bottle

test: setup test-deps
	$(PY) -m pytest -q

# Mutated inputs of every kind and random kills, with a larger budget than `make test`
# (FUZZ_EXAMPLES per fuzz test, KILL_ROUNDS rounds of SIGINT/SIGTERM/SIGKILL); docs/hardening.md.
FUZZ_EXAMPLES ?= 200
KILL_ROUNDS   ?= 5
fuzz: setup
	POINTSHAPE_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) POINTSHAPE_KILL_ROUNDS=$(KILL_ROUNDS) \
	  $(PY) -m pytest -q tests/fuzz tests/hardening

bench: setup
	$(PY) -m pytest tests/benchmarks --benchmark-enable --benchmark-only -q -s

lint: setup
	$(VENV)/bin/ruff check pointshape tests
	$(VENV)/bin/ruff format --check pointshape tests

setup: system-deps $(STAMP)

# Debian libraries that Open3D needs (it imports libusb; renders through Vulkan/lavapipe).
system-deps:
	@$(MAKE) --no-print-directory debs DEB_LIST="$(DEBS)" WHAT="Open3D needs"

# What `make test` needs beside them: Chromium opens the HTML reports.
test-deps:
	@$(MAKE) --no-print-directory debs DEB_LIST="$(TEST_DEBS)" WHAT="The browser tests need"

# Install the Debian packages of DEB_LIST that are missing (as root), or say how to.
debs:
	@missing=""; for p in $(DEB_LIST); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	  else \
	    echo "$(WHAT) Debian packages that are missing. Run:"; \
	    echo "  sudo apt-get install -y$$missing"; \
	    echo "then run make again."; exit 1; \
	  fi; \
	fi

# Open3D comes in two builds with one import folder: `open3d` (the package's dependency, what a
# plain `pip install pointshape` gets; OPEN3D_EXTRA=cuda) and the lighter `open3d-cpu`
# (OPEN3D_EXTRA=cpu, the default). For cpu the requirements are installed with open3d replaced
# by open3d-cpu (same version range, read from pyproject.toml), then the package itself with
# --no-deps, so pip never pulls the other build in. Switching removes both builds first; the
# last line fails, saying so, if the environment ends up with both anyway.
REQS   := $(VENV)/requirements-$(OPEN3D_EXTRA).txt
$(STAMP): pyproject.toml
	@case "$(OPEN3D_EXTRA)" in cpu|cuda) ;; *) echo "OPEN3D_EXTRA must be cpu or cuda"; exit 1;; esac
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	@if ls $(VENV)/.installed-* >/dev/null 2>&1 && [ ! -e $(STAMP) ]; then \
	  echo "switching the Open3D build to '$(OPEN3D_EXTRA)'"; \
	  $(PY) -m pip uninstall -q -y open3d open3d-cpu; rm -f $(VENV)/.installed-*; \
	fi
	$(PY) -c 'import re, sys, tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
	  cpu = sys.argv[1] == "cpu"; \
	  reqs = p["dependencies"] + p["optional-dependencies"]["dev"]; \
	  print("\n".join(re.sub(r"^open3d(?=[<>=!~ ;]|$$)", "open3d-cpu", r) if cpu else r for r in reqs))' \
	  $(OPEN3D_EXTRA) > $(REQS)
	$(PY) -m pip install -q -r $(REQS)
	$(PY) -m pip install -q --no-deps -e .
	$(PY) -c 'import sys, pointshape; sys.exit(pointshape.check_open3d_builds())'
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

clean:
	rm -rf $(VENV) outputs .pytest_cache .benchmarks
