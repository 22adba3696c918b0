# Two set-up commands: `make run` and `make test`. Both are idempotent.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
DEBS   := libusb-1.0-0 libvulkan1 mesa-vulkan-drivers libegl1 libgl1 libgomp1
# Set OPEN3D_EXTRA=cuda to install the CUDA `open3d` build instead of `open3d-cpu`.
OPEN3D_EXTRA ?= cpu
STAMP  := $(VENV)/.installed-$(OPEN3D_EXTRA)

.PHONY: run test bench fuzz lint system-deps setup clean

run: setup
	$(VENV)/bin/pointshape run pipelines/wine_bottle.yaml --out outputs/wine_bottle

test: setup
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
	@missing=""; for p in $(DEBS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	  else \
	    echo "Open3D needs Debian packages that are missing. Run:"; \
	    echo "  sudo apt-get install -y$$missing"; \
	    echo "then run make again."; exit 1; \
	  fi; \
	fi

# The two Open3D builds share one import folder: switching removes both, then installs one.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	@if ls $(VENV)/.installed-* >/dev/null 2>&1 && [ ! -e $(STAMP) ]; then \
	  echo "switching the Open3D build to '$(OPEN3D_EXTRA)'"; \
	  $(PY) -m pip uninstall -q -y open3d open3d-cpu; rm -f $(VENV)/.installed-*; \
	fi
	$(PY) -m pip install -q -e ".[$(OPEN3D_EXTRA),dev]"
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

clean:
	rm -rf $(VENV) outputs .pytest_cache .benchmarks
