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
# Sweeps (sweeps/*.yaml) and the CPU-scale reproduction; see docs/reports.md.
SCALE ?= cpu_small
FORCE ?=
JOBS ?= 1
LAUNCHER ?= local
SEEDS ?=
REPRODUCE_SCALE ?= cpu_small
# reproduce-cpu covers both datasets unless DATASET is given on the command line or environment.
REPRODUCE_DATASET := $(if $(filter file,$(origin DATASET)),all,$(DATASET))

.PHONY: install train test data tables bench gpu-wheelhouse lint format clean
.PHONY: sweep-table1 sweep-table23 sweep-table2 sweep-table3 sweep-fig56 reproduce-cpu reproduce-cpu-long

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet '$(TORCH)'
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

train: $(STAMP)
	$(PY) train.py $(ARGS)

# One pytest-xdist worker per core (TEST_JOBS=0: one process); the compiled-path tests share one.
TEST_JOBS ?= auto
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup $(ARGS)

data: $(STAMP)
	$(PY) -m stochmotion.data prepare --dataset $(DATASET) --source $(SOURCE) --cache-dir $(CACHE)

# Tables 1-3 (Markdown, LaTeX, CSV), Figures 4-6 and the samples GIF from the runs below RUNS.
# Existing reports in OUT are kept unless FORCE=1.
tables: $(STAMP)
	$(PY) -m stochmotion.reports --runs $(RUNS) --out $(OUT) $(if $(FORCE),--force) $(ARGS)

# make sweep-table1 SCALE=cpu_small|paper JOBS=n LAUNCHER=local|slurm SEEDS=0,1,2 ARGS="overrides"
sweep-table1 sweep-table23 sweep-fig56: $(STAMP)
	$(PY) -m stochmotion.reports.sweeps $(patsubst sweep-%,%,$@) --scale $(SCALE) --jobs $(JOBS) --launcher $(LAUNCHER) \
		$(if $(SEEDS),--seeds $(SEEDS)) --runs $(RUNS)/sweeps/$(SCALE) --out $(OUT)/sweeps/$(SCALE) -- $(ARGS)

sweep-table2 sweep-table3: sweep-table23

# make reproduce-cpu [DATASET=h36m|cmu]: resumable; finished steps are not redone.
reproduce-cpu: $(STAMP)
	$(PY) -m stochmotion.reports.reproduce --scale $(REPRODUCE_SCALE) --dataset $(REPRODUCE_DATASET) \
		--runs $(RUNS)/$(REPRODUCE_SCALE) --out $(OUT)/$(REPRODUCE_SCALE) $(ARGS)

# make reproduce-cpu-long: Human3.6M, 20K iterations, two teacher-forcing lengths, JOBS runs at a time.
# SETTINGS=cpu_long (or cpu_long_short_tf): one teacher-forcing length alone, reported into
# reports/cpu_long/<setting>/ (about 100 minutes on 2 cores for Yan and Mix-and-Match).
LONG_METHODS := yan,mixmatch
reproduce-cpu-long: $(STAMP)
	$(PY) -m stochmotion.reports.reproduce --scale cpu_long --dataset h36m --methods $(if $(METHODS),$(METHODS),$(LONG_METHODS)) \
		--jobs $(if $(filter 1,$(JOBS)),2,$(JOBS)) --runs $(RUNS)/cpu_long \
		$(if $(SETTINGS),--settings $(SETTINGS) --out $(OUT)/cpu_long/$(SETTINGS),--out $(OUT)/cpu_long) $(ARGS)

bench: $(STAMP)
	$(PY) bench/run.py --out $(OUT)/bench.json

# make gpu-wheelhouse: wheels of what a GPU machine's Python lacks (bench/gpu_check.sh installs them).
GPU_PYTHON_VERSION ?= 3.12
gpu-wheelhouse: $(STAMP)
	$(PY) -m pip download --no-deps --only-binary=:all: --python-version $(GPU_PYTHON_VERSION) --implementation cp \
		--platform manylinux2014_x86_64 -d wheelhouse hydra-core==1.3.8 omegaconf==2.3.1 roma==1.8.0
	$(PY) -m pip wheel --no-deps -w wheelhouse antlr4-python3-runtime==4.9.3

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
