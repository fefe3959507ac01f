# fastarm: `make demo` and `make test` set everything up from the project's own files.
SHELL := /bin/bash
export PATH := $(CURDIR)/.venv/bin:$(HOME)/.cargo/bin:$(PATH)

VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PYTHON ?= python3
RUST_SOURCES := $(shell find crates -name '*.rs' -o -name 'Cargo.toml') Cargo.toml pyproject.toml

.PHONY: setup demo test test-rust test-python clean

setup: $(STAMP)

# The virtual environment, the Rust extension (release build) and every Python dependency.
$(STAMP): $(RUST_SOURCES)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check 'maturin>=1.9,<2'
	$(BIN)/pip install --quiet --disable-pip-version-check --no-build-isolation -e '.[test]'
	touch $@

demo: setup

	$(BIN)/fastarm reproduce all --output-dir results

test: setup test-rust test-python

test-rust:
	cargo test --release --workspace --exclude fastarm-py

test-python: setup
	$(BIN)/pytest

clean:
	rm -rf $(VENV) target results
