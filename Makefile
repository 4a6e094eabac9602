# ssomotion — `make demo` and `make test` set up what they need on a fresh machine.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.setup-stamp
XVFB   := scripts/with-display.sh

.PHONY: setup demo test check bench clean

KERNELS := ssomotion/occupancy/_kernels_aot.digest

setup: $(STAMP) $(KERNELS)

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	@touch $(STAMP)

# the tri-plane kernels compiled ahead of time (numba.pycc): no JIT compiler loads at start-up;
# when the build fails the library compiles them just in time instead
$(KERNELS): $(STAMP) ssomotion/occupancy/kernels.py ssomotion/occupancy/build_kernels.py
	$(PY) -m ssomotion.occupancy.build_kernels || true

demo: setup
	$(PY) -m ssomotion demo --out out/demo

test: setup
	$(XVFB) $(PY) -m pytest -q $(PYTEST_ARGS)

# the edit loop: every test not marked slow (about 2-3 minutes here); `make test` runs them all
check: setup
	$(XVFB) $(PY) -m pytest -q -m "not slow" $(PYTEST_ARGS)

bench: setup
	$(PY) -m ssomotion bench triplane
	$(PY) -m ssomotion bench model
	$(PY) -m ssomotion bench synthesis
	$(PY) -m ssomotion bench viewer
	$(PY) -m ssomotion bench startup

clean:
	rm -rf out .pytest_cache
