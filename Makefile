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
	@echo "make node-deps   the Node.js packages of tools/viewer-check (the recordings' and live view's independent readers)"
	@echo "make wheel       build the tactile wheel into the virtualenv (maturin develop --release)"
	@echo "make test-wheel  the same in the dev profile, as the tests import it"
	@echo "make fuzz        each fuzz target for FUZZ_SECONDS (default 60; needs nightly and cargo-fuzz)"

# torch from PyPI brings ~5 GB of CUDA wheels, and a registry connection can
# break mid-file: pip retries and resumes each download (the resuming flag
# needs the upgraded pip), and the whole install is tried three times (wheels
# that arrived stay in pip's cache).
PIP_NET := --retries 10 --timeout 60
define pip_install
for try in 1 2 3; do \
  $(VPY) -m pip install --quiet $(PIP_NET) $(1) && break; \
  [ $$try -lt 3 ] || exit 1; echo "pip install $(1): attempt $$try failed, retrying" >&2; sleep 10; \
done
endef

$(VENV_STAMP): py/requirements-dev.txt
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(call pip_install,--upgrade pip)
	$(call pip_install,--resume-retries 20 -r py/requirements-dev.txt)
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

# The Node.js readers Foxglove uses (tools/viewer-check), pinned by its lock file.
VIEWER_CHECK := tools/viewer-check
VIEWER_CHECK_STAMP := $(VIEWER_CHECK)/node_modules/.tactile-$(shell sha256sum $(VIEWER_CHECK)/package-lock.json 2>/dev/null | cut -c1-12)

$(VIEWER_CHECK_STAMP): $(VIEWER_CHECK)/package-lock.json
	cd $(VIEWER_CHECK) && npm ci --no-audit --no-fund --ignore-scripts --loglevel=error
	touch $@

.PHONY: node-deps
node-deps: $(VIEWER_CHECK_STAMP)

.PHONY: cargo-test
# The venv and the Node.js readers come first: the signal crate's recording
# test decodes our MCAP files with the Python `mcap` package, the viewer test
# with tools/viewer-check, and CI=true makes both required.
cargo-test: venv node-deps
	cargo test --workspace --locked

.PHONY: wheel
wheel: venv
	if [ -f py/pyproject.toml ]; then \
	  VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH \
	    $(VENV)/bin/maturin develop --release --quiet -m py/Cargo.toml; \
	fi

.PHONY: test-wheel
# The wheel the tests import, in the dev profile: it reuses the dependencies
# `cargo test` has just built (the release wheel compiles them all again at
# full optimisation, minutes of CI for about 10 s less of pytest), and keeps
# debug assertions on. `make wheel` puts the release wheel back.
test-wheel: venv
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH \
	  $(VENV)/bin/maturin develop --quiet -m py/Cargo.toml

.PHONY: pytest
pytest: test-wheel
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
