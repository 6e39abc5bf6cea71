# The two set-up commands of the README: `make run` (main job) and `make test` (all tests).
# Both install missing Debian packages first (scripts/deps.sh).

OUT ?= out/robot-arm

.PHONY: deps run test build
deps:
	@bash scripts/deps.sh

build: deps
	cargo build --release

run: build
	./target/release/dmoc ocp
	./target/release/dmoc pareto --out $(OUT)

test: deps
	cargo test --release
