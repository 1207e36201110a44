# crankcrack — the two commands a fresh machine needs: `make demo` and `make test`.
# Both create .venv when missing: torch==2.13.0 first (the CPU build on these machines), then the
# package with its dev extras, in editable mode.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test bench install clean solid-tools

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	@touch $@

install: $(STAMP)

demo: $(STAMP)
	@mkdir -p runs/demo
	$(VENV)/bin/crankcrack modes --crankshaft data/crankshafts/paper_4cyl.toml --supports free --count 8 --compare-paper
	@echo
	$(VENV)/bin/crankcrack modes --crankshaft data/crankshafts/paper_4cyl.toml --supports bearings --count 8 --compare-paper
	@echo
	$(VENV)/bin/crankcrack crack-sweep --crankshaft data/crankshafts/single_cylinder.toml --crack-element 5 --depths 0:0.6:0.1 --plot runs/demo/fig6_single_cylinder.png
	@echo
	$(VENV)/bin/crankcrack simulate --crankshaft data/crankshafts/paper_4cyl.toml --rpm 1500 --crack 16:0.2 --out runs/demo/crack16_20pct.h5 --plot runs/demo/crack16_20pct_spectra.png
	@echo
	OMP_NUM_THREADS=1 $(VENV)/bin/crankcrack generate data/configs/demo.toml --out runs/demo/demo.h5 --workers 2
	$(PY) benchmarks/crack_separability.py runs/demo/demo.h5
	@echo
	$(VENV)/bin/crankcrack train --data runs/demo/demo.h5 --out runs/demo/model --config data/configs/train_default.toml
	$(VENV)/bin/crankcrack evaluate --model runs/demo/model/model.pt --data runs/demo/demo.h5 --out runs/demo/eval
	@echo "demo outputs are in runs/demo/"

# CalculiX for the solid-FE check; without it (no root, no network) that one test is skipped.
solid-tools:
	@command -v ccx >/dev/null 2>&1 || { command -v apt-get >/dev/null 2>&1 && \
	  { DEBIAN_FRONTEND=noninteractive apt-get install -y -q calculix-ccx >/dev/null 2>&1 || \
	    { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q calculix-ccx >/dev/null 2>&1; }; }; } || true
	@command -v ccx >/dev/null 2>&1 && echo "CalculiX: $$(command -v ccx)" || echo "warning: CalculiX (ccx) not installed; the solid-FE test will be skipped"

test: $(STAMP) solid-tools
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_modes.py
	$(PY) benchmarks/bench_transient.py
	$(PY) benchmarks/paper_section7.py
	OMP_NUM_THREADS=1 $(PY) benchmarks/bench_solvers.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
