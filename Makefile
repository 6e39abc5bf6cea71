# The two set-up commands of the README: `make run` (main job) and `make test` (fmt, clippy,
# doc and all tests; `.ci/run` is `make test`). Both install missing Debian packages first
# (scripts/deps.sh).

OUT ?= out/robot-arm
# MPI (distributed sample sweeps, src/sampling/mpi.rs): OpenMPI from Debian via scripts/deps.sh
FEATURES ?= --features mpi

.PHONY: deps run test build test-pyomo
deps:
	@bash scripts/deps.sh

build: deps
	cargo build --release $(FEATURES)

run: build
	./target/release/dmoc ocp
	./target/release/dmoc pareto --out $(OUT) --force

# Style, lints, docs, the import graph, then every test (the full .nl corpus too when it is
# present), the Pyomo round trip with the binary the tests built (one build), and a new cargo
# project outside the checkout that depends on dmoc (sharing this build's dependencies).
test: deps
	python3 scripts/import_graph.py --quiet
	@echo "make test: no circles in the import graph"
	cargo fmt --all --check
	@echo "make test: cargo fmt --check passed"
	cargo clippy --all-targets --release $(FEATURES) -- -D warnings
	@echo "make test: cargo clippy (warnings denied) passed"
	RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps $(FEATURES)
	@echo "make test: cargo doc (warnings denied) passed"
	cargo test --release $(FEATURES)
	bash scripts/pyomo_e2e.sh
	DMOC_DOWNSTREAM_FEATURES="$(patsubst --features,,$(FEATURES))" bash scripts/downstream.sh
	@bash scripts/corpus_note.sh

# AMPL solver protocol end to end with Pyomo from PyPI (creates .venv when missing).
test-pyomo: build
	bash scripts/pyomo_e2e.sh
