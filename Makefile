# The two set-up commands of the README: `make run` (main job) and `make test` (all tests).
# Both install missing Debian packages first (scripts/deps.sh).

OUT ?= out/robot-arm

.PHONY: deps run test build test-pyomo
deps:
	@bash scripts/deps.sh

build: deps
	cargo build --release

run: build
	./target/release/dmoc ocp
	./target/release/dmoc pareto --out $(OUT)

test: deps
	cargo test --release
	bash scripts/pyomo_e2e.sh
	@bash scripts/corpus_note.sh

# AMPL solver protocol end to end with Pyomo from PyPI (creates .venv when missing).
test-pyomo: deps
	bash scripts/pyomo_e2e.sh
