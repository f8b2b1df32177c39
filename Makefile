# drdp: two commands do all the set-up.
#   make demo   run the main job on the embedded default
#   make test   run the test suite
# Both fetch the native dependencies first (scripts/deps.py, idempotent, cached in ~/.cache/drdp).
PYTHON ?= python3
CARGO ?= cargo

.PHONY: deps demo test bench fmt clean-deps

deps:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "drdp: python3 is missing: install Python 3 with pip (apt install python3-pip) and rerun." >&2; exit 1; }
	@$(PYTHON) scripts/deps.py

test: deps
	$(CARGO) test --workspace --release

# Until the study lands (issue 7), the demo shows the simulation core: the model, a
# standing rollout with and without randomization, and the env speed.
demo: deps
	$(CARGO) build --release -p drdp-cli
	./target/release/drdp sim info
	./target/release/drdp sim rollout --policy zero --seconds 10 --randomize none
	./target/release/drdp sim rollout --policy zero --seconds 10 --randomize terrain,scale,init-state
	./target/release/drdp sim bench --threads 2 --seconds 5

bench: deps
	$(CARGO) bench -p drdp-sim

fmt:
	$(CARGO) fmt --all

clean-deps:
	rm -rf .deps
