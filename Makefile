# Two commands do all the set-up: `make run` (environment + default scenario) and
# `make test` (environment + the Rust agents + the whole test suite). `.ci/run` calls `make test`.
# `make rust` builds the Rust agents (agents/rust) once; cargo reuses agents/rust/target after
# that. `make run` does not build them: the default scenario's agents are Python, and `shoal run`
# of a scenario with `language = "rust"` groups stops at once naming `make rust` if they are
# missing.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CARGO ?= cargo
RUST_MANIFEST := agents/rust/Cargo.toml

.PHONY: venv run test lint bench clean rust

$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip setuptools wheel
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/shoal run

# One release build serves both the binaries and `cargo test --release` (same profile: the
# dependencies, zenoh above all, are compiled once).
rust:
	$(CARGO) build --release --manifest-path $(RUST_MANIFEST)

test: $(STAMP) rust
	$(BIN)/ruff check .
	$(CARGO) test --release --manifest-path $(RUST_MANIFEST)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
