# The two set-up commands of the README: `make run` (main job) and `make test` (fmt, clippy,
# doc and all tests; `.ci/run` is `make test`). Both install missing Debian packages first
# (scripts/deps.sh).

OUT ?= out/robot-arm
# MPI (distributed sample sweeps, src/distributed/): OpenMPI from Debian via scripts/deps.sh
FEATURES ?= --features mpi

.PHONY: deps run test build test-pyomo
deps:
	@bash scripts/deps.sh

build: deps
	cargo build --release $(FEATURES)

run: build
	./target/release/dmoc ocp
	./target/release/dmoc pareto --out $(OUT) --force

# Style, lints, docs, then every test (the full .nl corpus too when it is present).
test: deps
	cargo fmt --all --check
	@echo "make test: cargo fmt --check passed"
	cargo clippy --all-targets --release $(FEATURES) -- -D warnings
	@echo "make test: cargo clippy (warnings denied) passed"
	RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps $(FEATURES)
	@echo "make test: cargo doc (warnings denied) passed"
	cargo test --release $(FEATURES)
	bash scripts/pyomo_e2e.sh
	@bash scripts/corpus_note.sh

# AMPL solver protocol end to end with Pyomo from PyPI (creates .venv when missing).
test-pyomo: deps
	bash scripts/pyomo_e2e.sh
