# crankcrack — the two commands a fresh machine needs: `make demo` and `make test`.
# Both create .venv when missing: torch==2.13.0 first (the CPU build on these machines), then the
# package with its dev extras, in editable mode.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test bench install clean solid-tools acceptance

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	@touch $@

install: $(STAMP)

# The whole pipeline on a small dataset, with progress all the way: 2 min 34 s on a fresh clone with the
# venv installed (2 cores, 2026-12-17; a cold venv install adds ~3 minutes). Rerunning it reuses the
# finished dataset.
CC := $(VENV)/bin/crankcrack
demo: $(STAMP)
	@mkdir -p runs/demo reports
	@echo "== [1/7] the paper crankshaft against its Table 3 (free-free)"
	$(CC) modes --crankshaft data/crankshafts/paper_4cyl.toml --supports free --count 8 --compare-paper
	@echo "== [2/7] a 400-simulation realistic dataset (data/configs/demo.toml)"
	OMP_NUM_THREADS=1 $(CC) generate data/configs/demo.toml --out runs/demo/demo.h5 --workers 2 --store-phases
	@echo "== [3/7] how separable is it? (crack index and best single line, per depth band)"
	$(PY) benchmarks/crack_separability.py runs/demo/demo.h5
	@echo "== [4/7] training the classifier"
	$(CC) train --data runs/demo/demo.h5 --out runs/demo/model --config data/configs/train_default.toml
	@echo "== [5/7] evaluating it and the baselines on the held-out simulations"
	$(CC) evaluate --model runs/demo/model/model.pt --data runs/demo/demo.h5 --out runs/demo/eval
	@echo "== [6/7] physics report (runs the CLIs it reads, then the notebook)"
	$(CC) report physics --inputs runs/demo/physics --dataset runs/demo/demo.h5 --out reports/physics_report.html
	@echo "== [7/7] model report"
	$(CC) report model --model runs/demo/model/model.pt --eval runs/demo/eval --out reports/model_report.html
	@echo
	@echo "demo done. Reports: $(CURDIR)/reports/physics_report.html"
	@echo "                    $(CURDIR)/reports/model_report.html"
	@echo "Data, model and evaluation: $(CURDIR)/runs/demo/"

# Issue 7's acceptance figures from nothing, ≈ 3.2 h on 2 cores (README, "Results on the realistic
# protocol"): the 45,000-simulation training file (85 min) and the 5,000-simulation 30 dB test file,
# the crack signatures, the acceptance model (≈ 9 min), its evaluation against the baselines
# (≈ 17 min) and four speed-split runs (≈ 8 min each) scored by speed_extrapolation.py.
# Each step leaves a stamp in runs/acceptance/ when it has finished: rerunning `make acceptance`
# skips finished steps, and an interrupted generate or signatures run resumes where it stopped.
# A new 45k file keeps its crack signatures (`generate --store-signatures`: the same dataset hash,
# ≈ 950 MB instead of ≈ 570), which `signatures` then reads in seconds; a file already there, whole
# or partial, made without them is resumed as it was made, and its signatures are simulated (17.5 min).
ACC := runs/acceptance
SPEED_SEEDS := 0 1 2 3
acceptance: $(ACC)/.evaluated $(ACC)/speed_extrapolation.txt
	@echo
	@echo "acceptance figures: $(CURDIR)/$(ACC)/eval/metrics.json"
	@echo "                    $(CURDIR)/$(ACC)/speed_extrapolation.txt"

$(ACC)/.data45k: | $(STAMP)
	@mkdir -p $(ACC)
	@flag=--store-signatures; \
	if [ -f runs/union_intact45k.h5 ] && ! $(CC) info runs/union_intact45k.h5 --json 2>/dev/null | \
	    $(PY) -c 'import json, sys; t = sys.stdin.read(); sys.exit(bool(t) and not json.loads(t)["stored"]["signatures"])'; then \
	  flag=; echo "runs/union_intact45k.h5 was started without --store-signatures: resumed so, its signatures simulated next"; \
	fi; \
	echo "OMP_NUM_THREADS=1 $(CC) generate data/configs/realistic_union_intact.toml --samples 45000 --out runs/union_intact45k.h5 --workers 2 --store-phases $$flag"; \
	OMP_NUM_THREADS=1 $(CC) generate data/configs/realistic_union_intact.toml --samples 45000 --out runs/union_intact45k.h5 --workers 2 --store-phases $$flag
	@touch $@

$(ACC)/.test30db: | $(STAMP)
	@mkdir -p $(ACC)
	OMP_NUM_THREADS=1 $(CC) generate data/configs/realistic_union_intact_snr30.toml --samples 5000 --out runs/union_intact_snr30.h5 --workers 2 --store-phases
	@touch $@

# train_transplant_45k.toml reads its signatures from runs/signatures45k.npz; `signatures` reads them
# from the 45k file when it keeps them, and simulates them otherwise.
$(ACC)/.signatures: $(ACC)/.data45k
	OMP_NUM_THREADS=1 $(CC) signatures runs/union_intact45k.h5 --config data/configs/realistic_union_intact.toml --max-depth 0.2 --out runs/signatures45k.npz --workers 2
	@touch $@

$(ACC)/.trained: $(ACC)/.signatures
	$(CC) train --data runs/union_intact45k.h5 --out $(ACC)/model --config data/configs/train_transplant_45k.toml
	@touch $@

$(ACC)/.evaluated: $(ACC)/.trained $(ACC)/.test30db
	$(CC) evaluate --model $(ACC)/model/model.pt --data runs/union_intact_snr30.h5 --out $(ACC)/eval
	@touch $@

$(ACC)/.speed%: $(ACC)/.signatures
	$(CC) train --data runs/union_intact45k.h5 --out $(ACC)/speed_s$* --config data/configs/train_speed_extrapolation_transplant_45k.toml --seed $*
	@touch $@

$(ACC)/speed_extrapolation.txt: $(ACC)/.trained $(foreach s,$(SPEED_SEEDS),$(ACC)/.speed$(s))
	$(PY) benchmarks/speed_extrapolation.py $(ACC)/model/model.pt $(foreach s,$(SPEED_SEEDS),$(ACC)/speed_s$(s)/model.pt) --bootstrap 200 > $@.partial
	@mv $@.partial $@
	@cat $@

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
