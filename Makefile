# The one way to build, test, bench and lint tactile. README and .ci/run call these.
SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
# Bumped whenever py/requirements-dev.txt changes meaning, so `make venv` reinstalls.
VENV_STAMP := $(VENV)/.tactile-deps-$(shell sha256sum py/requirements-dev.txt 2>/dev/null | cut -c1-12)

.PHONY: help
help:
	@echo "make demo        run gatewayd on the shipped edge.toml with simulated operator and robot peers"
	@echo "make test        everything CI checks: fmt, clippy, docs, cargo tests, the Python wheel and pytest"
	@echo "make lint        cargo fmt --check, clippy with -D warnings, ruff and mypy over py/python"
	@echo "make bench       criterion latency benches (cargo bench)"
	@echo "make table3      Table 3: a bundle per method and architecture, timed by the Rust predictor bench"
	@echo "make soak        gatewayd for DURATION s (default 3600) under loss, kills and reloads, then its checks"
	@echo "make venv        the project virtualenv with the Python dependencies"
	@echo "make wheel       build the tactile wheel into the virtualenv (maturin develop --release)"
	@echo "make fuzz        each fuzz target for FUZZ_SECONDS (default 60; needs nightly and cargo-fuzz)"

$(VENV_STAMP): py/requirements-dev.txt
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -r py/requirements-dev.txt
	rm -f $(VENV)/.tactile-deps-*
	touch $@

.PHONY: venv
venv: $(VENV_STAMP)

.PHONY: fmt-check
fmt-check:
	cargo fmt --all -- --check

.PHONY: clippy
clippy:
	cargo clippy --workspace --all-targets --locked -- -D warnings

.PHONY: py-lint
# ruff and mypy over the Python package (settings in py/pyproject.toml).
py-lint: venv
	cd py && ../$(VENV)/bin/ruff check python && ../$(VENV)/bin/mypy

.PHONY: lint
lint: fmt-check clippy py-lint

.PHONY: doc
doc:
	RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

.PHONY: cargo-test
# The venv comes first: the signal crate's recording test decodes our MCAP files
# with the Python `mcap` package, and CI=true makes it required.
cargo-test: venv
	cargo test --workspace --locked

.PHONY: wheel
wheel: venv
	if [ -f py/pyproject.toml ]; then \
	  VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH \
	    $(VENV)/bin/maturin develop --release --quiet -m py/Cargo.toml; \
	fi

.PHONY: pytest
pytest: wheel
	if [ -d py/tests ]; then $(VPY) -m pytest -q py/tests; fi

.PHONY: test
test: venv lint doc cargo-test pytest

.PHONY: bench
bench:
	cargo bench --workspace

.PHONY: table3
# Table 3's inference times for every method and architecture: a bundle per
# method (the paper's GP-NN, GP+SFV, LeFo, LeFo+SFV) and architecture, trained
# briefly on the real trace (inference time depends on the network's shape, its
# inputs and layers, not on its weights; these bundles are for timing only; the
# SFV selection is the paper's value function's, `tactile sfv`'s default), then the Rust predictor bench
# times them beside the committed bundles; `tactile report` renders the record.
TABLE3 := target/tactile-table3
REAL_TRACE ?= ../shared/data/iotactilesim/sDB.txt
TABLE3_METHODS := gp-nn gp-sfv lefo lefo-sfv
table3: wheel
	test -f $(REAL_TRACE) || { echo "table3 needs the real trace at $(REAL_TRACE)" >&2; exit 1; }
	$(VENV)/bin/tactile sfv --trace $(REAL_TRACE) --side operator --out $(TABLE3)/sfv
	for m in $(TABLE3_METHODS); do for a in fc resnet lstm; do \
	  case $$m in *sfv) sel="--sfv $(TABLE3)/sfv/sfv-operator.json";; *) sel="";; esac; \
	  OMP_NUM_THREADS=1 $(VENV)/bin/tactile train --trace $(REAL_TRACE) --side operator --method $$m \
	    --arch $$a --epochs 1 --max-windows 512 --seed 0 $$sel \
	    --out $(TABLE3)/run/$$m-$$a --export $(TABLE3)/bundles/$$m-$$a || exit 1; \
	done; done
	TACTILE_BENCH_BUNDLES=$(abspath $(TABLE3))/bundles cargo bench --locked --workspace --bench predictor

.PHONY: soak
# The long-run check of gatewayd under faults (crates/soak;
# not part of CI): `make soak DURATION=3600` runs an hour and writes
# target/soak/<unix s>/summary.md.
DURATION ?= 3600
soak:
	cargo build --release --locked -p tactile-gatewayd -p tactile-soak --bins
	target/release/soak --duration-s $(DURATION)

.PHONY: demo
demo:
	cargo build --release --locked -p tactile-gatewayd --bins && cargo run --release --locked -p tactile-gatewayd --bin gatewayd -- --config edge.toml --demo

FUZZ_SECONDS ?= 60
FUZZ_TARGETS := wire config iotactilesim delimited npy client_server recording bundle direction

.PHONY: fuzz
# One target at a time, each growing its corpus in fuzz/corpus/<target>/ (see
# docs/fuzzing.md; minimise with `cargo +nightly fuzz cmin` before committing).
# No sanitizer: apart from zstd's C decoder (fuzzed upstream) the code under test is
# safe Rust; debug assertions make an arithmetic overflow a finding.
fuzz:
	cd fuzz && for t in $(FUZZ_TARGETS); do \
	  cargo +nightly fuzz run --sanitizer none --debug-assertions $$t -- \
	    -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=2048 -print_final_stats=1 || exit 1; \
	done
