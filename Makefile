# facers developer tasks. `make help` lists them.
PY ?= python3
SO := python/facers/_core$(shell $(PY) -c "import sysconfig; print(sysconfig.get_config_var('EXT_SUFFIX'))")

.PHONY: help install dev pyc test test-rust lint fmt bench clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-10s %s\n", $$1, $$2}'

install:  ## pip install . (builds the Rust extension from source)
	$(PY) -m pip install .

dev:  ## build the extension in place (release) for working from the source tree
	cargo build --release --features python --manifest-path rust/Cargo.toml
	cp target/release/libfacers_core.so $(SO)
	$(MAKE) pyc

pyc:  ## byte-compile python/facers, as an install does (a command then skips compiling it)
	$(PY) -m compileall -q python/facers

test:  ## the Python test suite against the installed package
	$(PY) -m pytest

test-rust:  ## the Rust unit and property tests
	cargo test --manifest-path rust/Cargo.toml

lint:  ## cargo fmt/clippy, ruff, mypy and stubtest
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings
	cargo clippy --all-targets --features python -- -D warnings
	$(PY) -m ruff check python tests benches
	$(PY) -m ruff format --check python tests benches
	$(PY) -m mypy
	$(PY) -m mypy.stubtest facers._core --allowlist .stubtest-allowlist

fmt:  ## format Rust and Python sources
	cargo fmt --all
	$(PY) -m ruff format python tests benches
	$(PY) -m ruff check --fix python tests benches

bench:  ## run every benchmark in benches/ (prints facers vs its peer), on the in-place build if any
	@if [ -f $(SO) ]; then echo "facers: the in-place build (python/)"; export PYTHONPATH=python; \
	else echo "facers: the installed package"; fi; \
	for f in benches/bench_*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

clean:  ## remove build products
	cargo clean
	rm -f $(SO)
