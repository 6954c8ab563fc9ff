# One place for the project's commands. `make report` and `make test` are the
# README's two fresh-machine commands; both set up the environment first.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
UV := $(VENV)/bin/uv
export OMP_NUM_THREADS ?= 1

.PHONY: setup demo report train bench test check lint rust-test py-test clean

# Create the venv with uv (from PyPI) and build the native module in release mode.
setup: $(VENV)/.deps-stamp
	$(VENV)/bin/maturin develop --release --uv --quiet
	@$(PY) -c "import flapmav_env, sys; print('flapmav_env', flapmav_env.__version__, 'ready in', sys.prefix)"

# torch comes from PyPI (its CUDA build); triton is not needed on CPU and is
# dropped by requirements/overrides.txt (saves ~1 GB).
$(VENV)/.deps-stamp: pyproject.toml requirements/overrides.txt
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check uv
	$(UV) pip install --quiet -p $(PY) --override requirements/overrides.txt \
		"maturin>=1.9,<2" "numpy>=1.24" "matplotlib>=3.7" "gymnasium>=1.1" \
		"stable-baselines3>=2.4" "tensorboard>=2.15" "tqdm>=4.66" "rich>=13" \
		"pytest>=8" "scipy>=1.11" "ruff>=0.6" "mypy>=1.10"
	touch $@

demo: setup
	$(VENV)/bin/flapmav demo

# The main job: the LQI-vs-learned report with the shipped residual policy.
report: setup
	$(VENV)/bin/flapmav report --policy models/residual_ppo_hover --direct-policy models/direct_ppo_hover --out report

# Train a residual policy from scratch (the shipped one's config).
train: setup
	$(VENV)/bin/flapmav train --config train/configs_residual_ppo_hover.json --out runs/residual_ppo_hover

bench: setup
	$(VENV)/bin/flapmav bench

lint: setup
	cargo fmt --all -- --check
	cargo clippy --release --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p flapmav-core --quiet
	$(VENV)/bin/ruff check flapmav_env tests train baselines benchmarks
	$(VENV)/bin/ruff format --check flapmav_env tests train baselines benchmarks
	$(PY) -m mypy flapmav_env
	$(PY) -m mypy.stubtest flapmav_env._core

rust-test:
	cargo test --release -p flapmav-core --quiet

py-test: setup
	$(PY) -m pytest -q

# The whole quality gate and test suite (what CI runs).
test: lint rust-test py-test

clean:
	rm -rf $(VENV) target
