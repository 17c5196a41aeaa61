# Two commands do all the set-up: `make run` (environment + default scenario) and
# `make test` (environment + the Rust agents + the whole test suite). `.ci/run` calls `make test`.
# `make rust` builds the Rust agents (agents/rust) once, and the world's native message loop
# (agents/rust/shoal-native, a Python extension in the same workspace, so zenoh is compiled
# once), copied to world/runtime/_native.abi3.so; cargo reuses agents/rust/target after that.
# `make run` does not build them: the default scenario's agents are Python, the world runs its
# message loop in Python without the extension (and says so), and `shoal run` of a scenario with
# `language = "rust"` groups stops at once naming `make rust` if they are missing.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CARGO ?= cargo
RUST_MANIFEST := agents/rust/Cargo.toml
# PyO3 builds the extension for the venv's Python (any >= 3.11: the stable ABI)
PYO3_PYTHON ?= $(if $(wildcard $(BIN)/python),$(abspath $(BIN)/python),$(shell command -v $(PYTHON)))
NATIVE := world/runtime/_native.abi3.so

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
	PYO3_PYTHON=$(PYO3_PYTHON) $(CARGO) build --release --manifest-path $(RUST_MANIFEST)
	cp agents/rust/target/release/lib_native.so $(NATIVE).tmp && mv -f $(NATIVE).tmp $(NATIVE)

test: $(STAMP) rust
	$(BIN)/ruff check .
	PYO3_PYTHON=$(PYO3_PYTHON) $(CARGO) test --release --manifest-path $(RUST_MANIFEST)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info $(NATIVE)
