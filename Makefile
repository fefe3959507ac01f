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

.PHONY: setup demo test test-rust test-c test-python capi c-example header clean

setup: $(STAMP)

# The virtual environment, the Rust extension (release build) and every Python dependency.
$(STAMP): $(RUST_SOURCES)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check 'maturin>=1.9,<2'
	$(BIN)/pip install --quiet --disable-pip-version-check --no-build-isolation -e '.[test]'
	touch $@

demo: setup

	$(BIN)/fastarm reproduce all --output-dir results

test: setup test-rust test-c test-python

test-rust:
	cargo test --release --workspace --exclude fastarm-py

test-python: setup c-example
	$(BIN)/pytest

# The C ABI: shared and static library, header checked by `cargo test -p fastarm-capi`.
capi:
	cargo build --release -p fastarm-capi

test-c: capi
	mkdir -p target/c
	gcc $(C_FLAGS) tests/c/test_capi.c -Ltarget/release -lfastarm -Wl,-rpath,$(CURDIR)/target/release $(C_LIBS) -o target/c/test_capi_shared
	gcc $(C_FLAGS) tests/c/test_capi.c target/release/libfastarm.a $(C_LIBS) -o target/c/test_capi_static
	target/c/test_capi_shared
	target/c/test_capi_static

c-example: capi
	mkdir -p target/c
	gcc $(C_FLAGS) examples/c/estimate_csv.c target/release/libfastarm.a $(C_LIBS) -o target/c/estimate_csv

header:
	FASTARM_WRITE_HEADER=1 cargo test --release -p fastarm-capi --test header

clean:
	rm -rf $(VENV) target results

# Benchmarks, not part of `make test`: criterion in the core (short measurement), then the
# side-by-side comparison with FilterPy and dynamax (the bench extra) into results/bench.json.
.PHONY: bench
bench: setup
	$(BIN)/pip install --quiet --disable-pip-version-check --no-build-isolation -e '.[test,bench]'
	cargo bench -p fastarm-core --bench filters -- --warm-up-time 1 --measurement-time 3
	mkdir -p results
	$(BIN)/fastarm bench --json results/bench.json
