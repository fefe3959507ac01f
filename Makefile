# fastarm: `make demo` and `make test` set everything up from the project's own files.
SHELL := /bin/bash
export PATH := $(CURDIR)/.venv/bin:$(HOME)/.cargo/bin:$(PATH)

VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PYTHON ?= python3
RUST_SOURCES := $(shell find crates -name '*.rs' -o -name 'Cargo.toml') Cargo.toml pyproject.toml

C_FLAGS := -std=c11 -Wall -Wextra -Werror -O2 -Icrates/fastarm-capi/include
C_LIBS := -lm -lpthread -ldl

.PHONY: setup demo lint test test-rust test-c test-python capi c-example header clean docs docs-results

setup: $(STAMP)

# The virtual environment, the Rust extension (the `python` profile: release with thin LTO), every Python dependency and
# the lint tools (the lint extra: ruff, mypy and the stubs mypy needs).
$(STAMP): $(RUST_SOURCES)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check 'maturin>=1.9,<2'
	$(BIN)/pip install --quiet --disable-pip-version-check --no-build-isolation -e '.[test,lint]'
	touch $@

demo: setup
	$(BIN)/fastarm sweep examples/sweeps/acceleration_payload.toml --output results/sweeps/acceleration_payload
	$(BIN)/fastarm reproduce all --output-dir results --sweep results/sweeps/acceleration_payload

test: setup lint test-rust test-c fuzz-smoke test-python

# `make test` builds the C libraries in the test profile (same optimisation, no LTO): the numerical
# tests already compiled the core there, and fat LTO would add minutes to every CI run. `make capi`
# alone builds what users embed (release).
CAPI_PROFILE ?= release
test: CAPI_PROFILE := test-release
CAPI_DIR = target/$(CAPI_PROFILE)
CAPI_BUILD = cargo build --profile $(CAPI_PROFILE) -p fastarm-capi
# ... and links them from where `test-rust` left them: `cargo test` builds the capi crate's cdylib
# and staticlib into target/test-release/deps but copies them up only in a non-test build, which
# would compile the core a second time for its own feature set (2-3 minutes of CI).
test: CAPI_DIR := target/test-release/deps
test: CAPI_BUILD := test -f target/test-release/deps/libfastarm.so


# Formatting, lints and types, Rust and Python; the first step of `make test`. The stub of the
# extension module is checked against the compiled module (stubtest), so it needs `setup`.
PY_SOURCES := python tests fuzz/python examples
lint: setup
	cargo fmt --all --check
	cd fuzz && cargo fmt --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(BIN)/ruff check $(PY_SOURCES)
	$(BIN)/ruff format --check $(PY_SOURCES)
	$(BIN)/mypy
	$(BIN)/python -m mypy.stubtest --mypy-config-file pyproject.toml fastarm._core

test-rust:
	cargo test --profile test-release --workspace --exclude fastarm-py

# On every core (pytest-xdist): one process's tests keep one core busy.
test-python: setup c-example chromium
	FASTARM_CAPI_LIBRARY=$(CURDIR)/$(CAPI_DIR)/libfastarm.so $(BIN)/pytest --numprocesses auto

# Headless Chromium for the report's render check (tests/test_report.py), from the system's
# packages: installed when it is missing and we may (root, apt-get, a package chromium or
# chromium-browser with a candidate version); otherwise a one-line stop naming what to install.
CHROMIUM_PACKAGES := chromium chromium-browser
NEED_CHROMIUM := make test needs Chromium for tests/test_report.py
.PHONY: chromium
chromium:
	@for browser in $(CHROMIUM_PACKAGES); do command -v $$browser > /dev/null && exit 0; done; \
	if [ "$$(id -u)" != 0 ] || ! command -v apt-get > /dev/null; then \
	    echo "$(NEED_CHROMIUM): install the system package chromium (or chromium-browser), then run it again" >&2; \
	    exit 1; \
	fi; \
	apt-get update -qq || true; \
	package=$$(for p in $(CHROMIUM_PACKAGES); do \
	    apt-cache policy $$p 2> /dev/null | grep -q 'Candidate: [^(]' && { echo $$p; break; }; done); \
	if [ -z "$$package" ]; then \
	    echo "$(NEED_CHROMIUM): apt-get offers neither $(CHROMIUM_PACKAGES); install Chromium, then run it again" >&2; \
	    exit 1; \
	fi; \
	echo "apt-get install $$package (for tests/test_report.py)"; \
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$package > /dev/null || { \
	    echo "$(NEED_CHROMIUM): apt-get install $$package failed; install Chromium, then run it again" >&2; exit 1; }

# The C ABI: shared and static library, header checked by `cargo test -p fastarm-capi`.
capi:
	$(CAPI_BUILD)

test-c: capi
	mkdir -p target/c
	gcc $(C_FLAGS) tests/c/test_capi.c -L$(CAPI_DIR) -lfastarm -Wl,-rpath,$(CURDIR)/$(CAPI_DIR) $(C_LIBS) -o target/c/test_capi_shared
	gcc $(C_FLAGS) tests/c/test_capi.c $(CAPI_DIR)/libfastarm.a $(C_LIBS) -o target/c/test_capi_static
	target/c/test_capi_shared
	target/c/test_capi_static

c-example: capi
	mkdir -p target/c
	gcc $(C_FLAGS) examples/c/estimate_csv.c $(CAPI_DIR)/libfastarm.a $(C_LIBS) -o target/c/estimate_csv

# Real-time loop measurement (not part of `make test`): the PAR2 controller + observer + plant at
# 2 kHz, then the five-bar's feedback linearisation + EKF + plant at 1 kHz, against absolute
# deadlines for RT_SECONDS each; reports latency percentiles and deadline misses.
.PHONY: rt-check
RT_SECONDS ?= 10
rt-check: capi
	mkdir -p target/c
	gcc $(C_FLAGS) examples/c/rt_check.c $(CAPI_DIR)/libfastarm.a $(C_LIBS) -o target/c/rt_check
	target/c/rt_check $(RT_SECONDS)

header:
	FASTARM_WRITE_HEADER=1 cargo test --profile test-release -p fastarm-capi --test header

clean:
	rm -rf $(VENV) target results

# The measured tables of README.md and docs/*.md, rewritten from the results files committed in
# docs/results/ (standard library only); `python3 tools/docs_tables.py --check` says which are stale.
docs:
	$(PYTHON) tools/docs_tables.py

# After `make demo` (and `make bench` for the benchmark tables): run the Monte Carlo, copy the new
# results into docs/results/ (the sweep reduced to its means), then rewrite the tables.
docs-results: setup
	mkdir -p results
	$(BIN)/fastarm montecarlo fivebar --runs 1000 --filter ekf,ukf --json results/montecarlo.json
	$(BIN)/fastarm montecarlo fivebar --runs 1000 --filter ekf,ukf --formulation paper --json results/montecarlo_paper.json
	$(BIN)/python tools/docs_tables.py --refresh results --criterion target/criterion

# Benchmarks, not part of `make test`: criterion in the core (short measurement), then the
# side-by-side comparison with FilterPy and dynamax (the bench extra) into results/bench.json.
.PHONY: bench
bench: setup
	$(BIN)/pip install --quiet --disable-pip-version-check --no-build-isolation -e '.[test,bench]'
	cargo bench -p fastarm-core --bench filters -- --warm-up-time 1 --measurement-time 3
	mkdir -p results
	$(BIN)/fastarm bench --json results/bench.json
	$(BIN)/fastarm bench --arm --json results/bench_arm.json

# Fuzzing, with cargo-fuzz (libFuzzer, nightly Rust) for the TOML parameter reader and the C
# ABI, and atheris for the Python CSV reader (the `fuzz` extra). `make fuzz-smoke` (part of
# `make test`) runs each target for FUZZ_SMOKE_SECONDS, built without optimisation and without
# AddressSanitizer (80 s of build on 2 cores instead of 108 s with it, and 3 minutes optimised, for
# a run that only has to reach the shallow paths; the Rust is safe but for the C ABI's pointer
# handling, which `make fuzz` checks under ASan), `make fuzz` for FUZZ_SECONDS each, optimised.
# Corpora grow in fuzz/corpus/ (not in git) from the seeds in fuzz/seeds/; a crash is written
# to fuzz/artifacts/<target>/ (cargo-fuzz) or ./crash-* (atheris) and fails the run.
.PHONY: fuzz fuzz-smoke fuzz-tools
FUZZ_TARGETS := toml_parameters c_abi
FUZZ_SMOKE_SECONDS ?= 10
FUZZ_SECONDS ?= 600
FUZZ_STAMP := $(VENV)/.fuzz-installed

# cargo-fuzz is a driver whose speed does not matter: built unoptimised, 24 s instead of 37 s.
fuzz-tools: setup $(FUZZ_STAMP)
	@rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
	@command -v cargo-fuzz > /dev/null || cargo install --locked --debug cargo-fuzz

$(FUZZ_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["fuzz"]))' > $(VENV)/fuzz-requirements.txt
	$(BIN)/pip install --quiet --disable-pip-version-check -r $(VENV)/fuzz-requirements.txt
	touch $@

define fuzz_run
	cd fuzz && cargo +nightly fuzz build $(2)
	cd fuzz && for target in $(FUZZ_TARGETS); do \
	    mkdir -p corpus/$$target && \
	    cargo +nightly fuzz run $(2) $$target corpus/$$target seeds/$$target -- -max_total_time=$(1) -print_final_stats=1 -print_funcs=0 || exit 1; \
	done
	mkdir -p fuzz/corpus/measurement_csv
	$(BIN)/python fuzz/python/fuzz_measurement_csv.py fuzz/corpus/measurement_csv fuzz/seeds/measurement_csv \
	    -max_total_time=$(1) -print_final_stats=1
endef

fuzz-smoke: fuzz-tools
	$(call fuzz_run,$(FUZZ_SMOKE_SECONDS),--dev --sanitizer none)

fuzz: fuzz-tools
	$(call fuzz_run,$(FUZZ_SECONDS),)
