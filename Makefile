# Two commands on a fresh machine: `make train` (synthetic default) and `make test`.
# Both create .venv and install the project into it first if needed.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# The CPU build; a CUDA machine may set TORCH='torch==2.13.0' from its own index.
TORCH ?= torch==2.13.0
STAMP := $(VENV)/.installed

DATASET ?= h36m
SOURCE ?= ../shared/data/$(if $(filter cmu,$(DATASET)),cmu_mocap.zip,h3.6m.zip)
CACHE ?= .cache/stochmotion
RUNS ?= runs
OUT ?= reports
ARGS ?=
# Sweeps (sweeps/*.yaml) and the CPU-scale reproduction; see docs/reports.md. SCALE and
# REPRODUCE_SCALE name a scale: an experiment with a `scale:` block, conf/experiment/<scale>.yaml,
# which holds all its options (training, `eval:`, the drivers'); nothing of a scale is set here.
SCALE ?= cpu_small
FORCE ?=
JOBS ?= 1
LAUNCHER ?= local
SEEDS ?=
REPRODUCE_SCALE ?= cpu_small
# reproduce-cpu covers both datasets unless DATASET is given on the command line or environment.
REPRODUCE_DATASET := $(if $(filter file,$(origin DATASET)),all,$(DATASET))

.PHONY: install constraints train test data tables docs bench gpu-wheelhouse lint format clean
.PHONY: sweep-table1 sweep-table23 sweep-table2 sweep-table3 sweep-fig56 reproduce-cpu reproduce-cpu-long
.PHONY: reproduce-positions capacity

# Pinned versions: constraints/py<X.Y>.txt holds the exact versions CI passed with for that Python;
# `make install` uses it when it exists. LATEST=1 installs the newest versions pyproject.toml
# allows instead (then run `make test`, and `make constraints` to pin what passed).
PYVER := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
CONSTRAINTS ?= constraints/py$(PYVER).txt
LATEST ?=
PINNED := $(if $(LATEST),,$(wildcard $(CONSTRAINTS)))
PIP_PINNED := $(if $(PINNED),-c $(PINNED))

install: $(STAMP)

# The project is built with the environment's own setuptools (pinned too), not a fresh download.
$(STAMP): pyproject.toml $(PINNED)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "installing $(if $(PINNED),the versions pinned in $(PINNED),the latest versions pyproject.toml allows$(if $(LATEST),, (no $(CONSTRAINTS))))"
	$(PY) -m pip install --quiet --upgrade pip $(PIP_PINNED)
	$(PY) -m pip install --quiet '$(TORCH)' 'setuptools>=77' $(PIP_PINNED)
	$(PY) -m pip install --quiet --no-build-isolation -e '.[dev]' $(PIP_PINNED)
	echo "$(if $(PINNED),pinned $(PINNED),latest)" > $(STAMP)  # tests/test_install.py reads which

# make constraints: pin the versions of a fresh install of the latest allowed versions into
# $(CONSTRAINTS). Run it when pyproject.toml's dependencies change or to move to newer releases,
# then `make test` with them (CI runs the pinned set) and commit the file.
FRESH := .cache/constraints-venv
constraints:
	rm -rf $(FRESH) && $(PYTHON) -m venv $(FRESH)
	$(FRESH)/bin/python -m pip install --quiet --upgrade pip
	$(FRESH)/bin/python -m pip install --quiet '$(TORCH)' 'setuptools>=77'
	$(FRESH)/bin/python -m pip install --quiet --no-build-isolation -e '.[dev]'
	mkdir -p $(dir $(CONSTRAINTS))
	{ echo "# Exact versions of a fresh 'make install LATEST=1' on Python $(PYVER) ($$(uname -m)), made by"; \
	  echo "# 'make constraints' on $$(date -u +%Y-%m-%d); 'make install' installs these. Regenerate when"; \
	  echo "# pyproject.toml's dependencies change or to move to newer releases, then run 'make test'."; \
	  $(FRESH)/bin/python -m pip freeze --all --exclude-editable | grep -v '^pip==' | sed -E 's/^([^=]+==[^+]+)[+].*/\1/'; } \
	  > $(CONSTRAINTS)  # local labels dropped: torch==X pins a CPU or a CUDA build of X alike
	rm -rf $(FRESH)
	@echo "wrote $(CONSTRAINTS): run 'make install && make test' with it, then commit it"

train: $(STAMP)
	$(PY) train.py $(ARGS)

# One pytest-xdist worker per core (TEST_JOBS=0: one process); the compiled-path tests share one.
TEST_JOBS ?= auto
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup $(ARGS)

data: $(STAMP)
	$(PY) -m stochmotion.data prepare --dataset $(DATASET) --source $(SOURCE) --cache-dir $(CACHE)

# Tables 1-3 (Markdown, LaTeX, CSV), the claims' verdicts, Figures 4-6 and the samples GIF from the runs
# below RUNS; the position protocol's table and figures from its archived records (OUT/position_protocol/runs);
# the capacity point (cpu_long_short_tf at 128 and 256 units) once the 256-unit runs are archived;
# then the README's verdict blocks from the committed reports' claims.csv.
# Existing reports in OUT are kept unless FORCE=1.
POSITION_RECORDS := $(OUT)/position_protocol/runs
CAPACITY_RUNS := $(OUT)/cpu_long/cpu_long_short_tf/runs $(OUT)/cpu_long/cpu_long_short_tf_h256/runs
tables: $(STAMP)
	$(PY) -m stochmotion.reports --runs $(RUNS) --out $(OUT) $(if $(FORCE),--force) $(ARGS)
	$(if $(wildcard $(POSITION_RECORDS)),$(PY) -m stochmotion.reports.positions --records $(POSITION_RECORDS) --out $(OUT)/position_protocol)
	$(if $(filter 2,$(words $(wildcard $(CAPACITY_RUNS)))),$(MAKE) --no-print-directory capacity)
	$(MAKE) --no-print-directory docs

# make capacity: cpu_long_short_tf's Yan and Mix-and-Match at 128 and 256 units side by side
# (OUT/cpu_long/capacity: capacity.md, capacity.json, capacity.png; stochmotion.reports.capacity).
capacity: $(STAMP)
	$(PY) -m stochmotion.reports.capacity --runs $(CAPACITY_RUNS) --out $(OUT)/cpu_long/capacity

# make docs: the README's verdict and capacity blocks and the documents whose numbers come from generated files
# (docs/templates/ -> docs/performance.md, docs/evaluators.md, reports/*/FINDINGS.md, reports/position_protocol/DATA.md), from what reports/ holds now;
# run it after a reproduction or a benchmark. tests/test_fill.py and tests/test_docs.py check it.
docs: $(STAMP)
	$(PY) -m stochmotion.reports.claims --readme README.md
	$(PY) -m stochmotion.reports.fill

# make sweep-table1 SCALE=cpu_small|paper JOBS=n LAUNCHER=local|slurm SEEDS=0,1,2 ARGS="overrides"
sweep-table1 sweep-table23 sweep-fig56: $(STAMP)
	$(PY) -m stochmotion.drivers.sweeps $(patsubst sweep-%,%,$@) --scale $(SCALE) --jobs $(JOBS) --launcher $(LAUNCHER) \
		$(if $(SEEDS),--seeds $(SEEDS)) --runs $(RUNS)/sweeps/$(SCALE) --out $(OUT)/sweeps/$(SCALE) -- $(ARGS)

sweep-table2 sweep-table3: sweep-table23

# make reproduce-cpu [DATASET=h36m|cmu] [SEEDS=0,1,2]: resumable; finished steps are not redone.
reproduce-cpu: $(STAMP)
	$(PY) -m stochmotion.drivers.reproduce --scale $(REPRODUCE_SCALE) --dataset $(REPRODUCE_DATASET) \
		$(if $(SEEDS),--seeds $(SEEDS)) --runs $(RUNS)/$(REPRODUCE_SCALE) --out $(OUT)/$(REPRODUCE_SCALE) $(ARGS)

# make reproduce-cpu-long: Human3.6M, 20K iterations, two teacher-forcing lengths, JOBS runs at a time.
# SETTINGS=cpu_long (or cpu_long_short_tf): one teacher-forcing length alone, reported into
# reports/cpu_long/<setting>/ (about 100 minutes on 2 cores for Yan and Mix-and-Match).
# SETTINGS=cpu_long_short_tf_h256: the same at 256 units, then `make capacity` sets the widths side by side.
# LONG_METHODS: what this target trains unless METHODS is given; a Makefile default, not a scale's
# (the driver trains every method at any scale unless --methods says otherwise).
LONG_METHODS := yan,mixmatch
reproduce-cpu-long: $(STAMP)
	$(PY) -m stochmotion.drivers.reproduce --scale cpu_long --dataset h36m --methods $(if $(METHODS),$(METHODS),$(LONG_METHODS)) \
		--jobs $(if $(filter 1,$(JOBS)),2,$(JOBS)) $(if $(SEEDS),--seeds $(SEEDS)) --runs $(RUNS)/cpu_long \
		$(if $(SETTINGS),--settings $(SETTINGS) --out $(OUT)/cpu_long/$(SETTINGS),--out $(OUT)/cpu_long) $(ARGS)
	$(if $(filter cpu_long_short_tf_h256,$(SETTINGS)),$(MAKE) --no-print-directory capacity)

# make reproduce-positions [METHODS=mixmatch,yan] [SEEDS=0,1,2]: the position protocol (SPEC 4.4) of
# DLow, GSPS, BeLFusion and HumanMAC: every scheme at 10K iterations, JOBS runs at a time (default 2),
# each evaluated at K = 50 over every test window, zero velocity beside them; the table, the APD-ADE
# figure and the samples into reports/position_protocol/. Resumable, like the others.
# SETTINGS=position_protocol_root_increments: the root's rotation as the release's increments.
reproduce-positions: $(STAMP)
	$(PY) -m stochmotion.drivers.reproduce --scale position_protocol $(if $(METHODS),--methods $(METHODS)) \
		--jobs $(if $(filter 1,$(JOBS)),2,$(JOBS)) $(if $(SEEDS),--seeds $(SEEDS)) --runs $(RUNS)/position_protocol \
		$(if $(SETTINGS),--settings $(SETTINGS)) --out $(OUT)/position_protocol $(ARGS)

bench: $(STAMP)
	$(PY) bench/run.py --out $(OUT)/bench.json

# make gpu-wheelhouse: wheels of what a GPU machine's Python lacks (bench/gpu_check.sh installs them).
GPU_PYTHON_VERSION ?= 3.12
gpu-wheelhouse: $(STAMP)
	$(PY) -m pip download --no-deps --only-binary=:all: --python-version $(GPU_PYTHON_VERSION) --implementation cp \
		--platform manylinux2014_x86_64 -d wheelhouse $(call pinned,hydra-core omegaconf roma setuptools)
	$(PY) -m pip wheel --no-deps -w wheelhouse $(call pinned,antlr4-python3-runtime)

# $(call pinned,NAMES): NAME==VERSION of each name from the constraints (NAME alone if not pinned).
pinned = $(foreach name,$(1),$(or $(shell grep -m1 -i '^$(name)==' $(CONSTRAINTS) 2>/dev/null),$(name)))

# make lint: what CI checks besides the tests (and .pre-commit-config.yaml's hooks): the format,
# ruff's rules and mypy's types. make format rewrites what the first two can fix.
LINT_PATHS := src baselines metrics tests bench train.py evaluate.py
lint: $(STAMP)
	$(PY) -m ruff format --check $(LINT_PATHS)
	$(PY) -m ruff check $(LINT_PATHS)
	$(PY) -m mypy

format: $(STAMP)
	$(PY) -m ruff format $(LINT_PATHS)
	$(PY) -m ruff check --fix $(LINT_PATHS)

clean:
	rm -rf $(CACHE) .pytest_cache
