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

# Until the study lands (issue 7), the demo shows the stages built so far: the model, standing
# rollouts with and without randomization, the env speed, the reference motions, and a short
# expert training run with its evaluation.
demo: deps
	$(CARGO) build --release -p drdp-cli
	./target/release/drdp sim info
	./target/release/drdp sim rollout --policy zero --seconds 10 --randomize none
	./target/release/drdp sim rollout --policy zero --seconds 10 --randomize terrain,scale,init-state
	./target/release/drdp sim bench --threads 2 --seconds 5
	./target/release/drdp motions synth --out runs/demo/motions
	./target/release/drdp expert train --config configs/quick/expert-flat.toml --out runs/demo/expert --iterations 20 --resume
	./target/release/drdp expert eval --checkpoint runs/demo/expert --target flat --envs 20
	./target/release/drdp collect --expert runs/demo/expert --setup all --size 20K --out runs/demo/data-all-20K --transitions-per-file 10000
	./target/release/drdp dataset verify runs/demo/data-all-20K
	./target/release/drdp dp train --dataset runs/demo/data-all-20K --config configs/quick/dp-demo.toml --out runs/demo/dp --checkpoint-every 100
	./target/release/drdp dp eval --checkpoint runs/demo/dp --target flat --envs 10 --ddim-steps 5

bench: deps
	$(CARGO) bench -p drdp-sim

fmt:
	$(CARGO) fmt --all

clean-deps:
	rm -rf .deps
