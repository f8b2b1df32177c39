# drdp: two commands do all the set-up.
#   make demo   run the main job on the embedded default
#   make test   run the test suite
# Both fetch the native dependencies first (scripts/deps.py, idempotent, cached in ~/.cache/drdp).
# `make deps GPU=1` also fetches the CUDA libraries for `drdp dp train --device cuda`.
PYTHON ?= python3
CARGO ?= cargo

.PHONY: deps demo test slurm-test bench fmt clean-deps

deps:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "drdp: python3 is missing: install Python 3 with pip (apt install python3-pip) and rerun." >&2; exit 1; }
	@$(PYTHON) scripts/deps.py $(if $(GPU),--gpu,)

test: deps
	$(CARGO) test --workspace --release

# The study on a one-node Slurm brought up on this machine (scripts/slurm-local.sh): needs root
# and `apt-get install slurm-wlm munge`. `make test` runs it too when those are present.
slurm-test: deps
	DRDP_REQUIRE_SLURM=1 $(CARGO) test --release -p drdp-cli --test slurm_local -- --nocapture

# The quick study end to end with the shipped expert: collect 3 setups × 2 sizes, train a
# small diffusion policy on each, evaluate on both targets, print the paper-layout table and
# write the report (index.html with videos, Markdown, LaTeX, CSV, plots). Resumable: rerun to
# continue after a kill.
demo: deps
	$(CARGO) build --release -p drdp-cli
	./target/release/drdp study --preset quick --out runs/study-quick
	./target/release/drdp report runs/study-quick --out runs/study-quick/report --videos 4 > /dev/null
	@echo "report: open runs/study-quick/report/index.html (tables, plots, a 4 s video per setup); Markdown: report.md"

bench: deps
	$(CARGO) bench -p drdp-sim

fmt:
	$(CARGO) fmt --all

clean-deps:
	rm -rf .deps
