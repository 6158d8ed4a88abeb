# Entry points.  `make run` and `make test` do all the set-up on a fresh clone:
# a virtual environment with the pinned packages, then the FMUs, then the job.
PYTHON ?= python3
VENV   := .venv
VPY    := $(VENV)/bin/python
# the venv is remade when pyproject.toml or constraints.txt changes
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml constraints.txt | sha1sum | cut -c1-12)

FMU_SRC  := $(wildcard modelica/*.mo)
FMUS     := $(patsubst modelica/%.mo,fmus/%.fmu,$(FMU_SRC))
BUILD_IN := fmus/build.py $(wildcard fmus/shell/*)

# Options for `make run` / `make case` (see `python -m orchestrator run --help`).  Without OUT
# each run gets its own folder runs/<case>-<condition>-<time>/ and runs/latest points at it.
CASE ?= cases/f16_spice
OUT  ?=
ARGS ?=

.PHONY: all run test constraints pyc fmus bench bench-campaign bench-probabilistic stress-foreign case freedrop campaign montecarlo boundary cts tune examples contract-doc reference-check clean venv help
all: run

help:
	@echo "make run    - nominal F-16/SPICE release and its report (runs/latest/report.html)"
	@echo "make test   - the test suite"
	@echo "make fmus   - build the FMUs from modelica/ (only what changed)"
	@echo "make constraints - regenerate constraints.txt (the tested package set) from .venv"
	@echo "make case CASE=cases/eglin_wpfs ARGS='--mach 0.9'  - any case, any condition"
	@echo "make bench  - benchmarks (FMU stepping, master step, release wall time)"
	@echo "make montecarlo - P(d_min < 1 in) under every tolerance at once, Sobol indices (runs/montecarlo)"
	@echo "make boundary   - the Mach x altitude boundary where d_min = 3 in (runs/boundary)"

# the package (editable, so .venv/bin/storesep runs this checkout) with exactly the tested set of
# constraints.txt; pyproject.toml holds the ranges
venv: $(STAMP)
$(STAMP): pyproject.toml constraints.txt
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "Python 3.11 is required, found " + sys.version' 
	@command -v gcc >/dev/null || (apt-get update && apt-get install -y gcc)
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[test]'
	rm -f $(VENV)/.installed-*
	touch $@

# constraints.txt anew from .venv: after changing a range in pyproject.toml, install what it asks for
# without the old pins (pip changes only what is missing or out of range), then freeze the whole venv
# (the project itself left out); then `make test`
constraints:
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "Python 3.11 is required, found " + sys.version'
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	{ printf '%s\n' \
	  "# The exact set of packages the test suite passed with (Python 3.11, Linux x86_64)." \
	  "# pyproject.toml says what the code needs (ranges); this file pins what was tested:" \
	  "#   pip install -c constraints.txt -e '.[test]'    (what make venv does)" \
	  "# Made by make constraints: pip freeze --exclude-editable of .venv, the project itself left out" \
	  "# (a line for a package the project does not need installs nothing: a constraint only pins)." \
	  "# Regenerate it with make constraints after changing a dependency in pyproject.toml."; \
	  $(VPY) -m pip freeze --exclude-editable --disable-pip-version-check | grep -iv '^storesep=='; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

# the package's bytecode, written now: an environment with PYTHONDONTWRITEBYTECODE set would
# otherwise compile every module in every process (0.07-0.1 s of each run and campaign worker);
# compileall skips what is up to date
pyc: $(STAMP)
	@$(VPY) -m compileall -q -j 0 orchestrator fmus >/dev/null

fmus: $(FMUS)
fmus/%.fmu: modelica/%.mo $(BUILD_IN) | $(STAMP)
	$(VPY) -m fmus.build $<

run: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator run $(CASE) $(if $(OUT),--out $(OUT)) $(ARGS)

# any case, any condition, optionally other FMUs:
#   make case CASE=cases/eglin_wpfs ARGS="--mach 0.9" STORE_FMU=path.fmu EJECTOR_FMU=path.fmu
STORE_FMU ?=
EJECTOR_FMU ?=
case: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator run $(CASE) $(if $(OUT),--out $(OUT)) $(if $(STORE_FMU),--store-fmu $(STORE_FMU)) $(if $(EJECTOR_FMU),--ejector-fmu $(EJECTOR_FMU)) $(ARGS)

freedrop: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator freedrop --out runs/freedrop

# the whole SPICE campaign: envelope, stage 1 (Table 1), stage 2 (Table 2), superposition, report
WORKERS ?=
campaign: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator campaign $(CASE) --out runs/campaign $(if $(WORKERS),--workers $(WORKERS)) $(if $(STORE_FMU),--store-fmu $(STORE_FMU)) $(if $(EJECTOR_FMU),--ejector-fmu $(EJECTOR_FMU)) $(ARGS)

# Monte Carlo at the case's [nominal] point (every tolerance of tolerances.toml at once), the Sobol
# indices beside the one-at-a-time ranking; ARGS e.g. "--samples 4096 --subset 500 --span S2"
montecarlo: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator montecarlo $(CASE) --out runs/montecarlo $(if $(WORKERS),--workers $(WORKERS)) $(ARGS)

# the Mach x altitude boundary where the nominal d_min is 3 in, tank configuration, span S2
boundary: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator boundary $(CASE) --configuration tank --span S2 --mach-range 0.8 1.2 --altitude-range 0 30000 --out runs/boundary $(if $(WORKERS),--workers $(WORKERS)) $(ARGS)

# CTS vs simulation (paper Figs. 6-9): an erroneous (S1) and a correct (S2) CTS warning
cts: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator cts cases/f16_spice --trajectory cases/f16_spice/cts/cts_tank_S1_M095_8000ft.csv --carriage cases/f16_spice/cts/carriage_cts_tank_S1_X4.csv --out runs/cts_S1
	$(VPY) -m orchestrator cts cases/f16_spice --trajectory cases/f16_spice/cts/cts_tank_S2_M095_8000ft.csv --carriage cases/f16_spice/cts/carriage_cts_tank_S2_X4.csv --out runs/cts_S2

# fit aero deltas and ejection efficiency to a measured release
tune: $(STAMP) $(FMUS) pyc
	$(VPY) -m orchestrator tune cases/f16_spice --spec cases/f16_spice/flight_test/tuning.toml --out runs/tune

# regenerate the synthetic CTS and flight-test example files after changing the data
examples: $(STAMP) $(FMUS) pyc
	$(VPY) cases/f16_spice/cts/make_example.py
	$(VPY) cases/f16_spice/flight_test/make_example.py

contract-doc: $(STAMP)
	$(VPY) -m orchestrator fmu-contract

test: $(STAMP) $(FMUS) pyc
	$(VPY) -m pytest -q

# the SPICE nominal d_min, the Eglin history and the 420-release campaign table, to the last digit
reference-check: $(STAMP) $(FMUS) pyc
	$(VPY) tests/reference/reference_results.py --check

bench: $(STAMP) $(FMUS) pyc
	$(VPY) benchmarks/bench_fmu.py
	$(VPY) benchmarks/bench_aero.py
	$(VPY) benchmarks/bench_clearance.py
	$(VPY) benchmarks/bench_release.py
	$(VPY) benchmarks/bench_peers.py

bench-campaign: $(STAMP) $(FMUS) pyc
	$(VPY) benchmarks/bench_campaign.py

# many CLI releases with pythonfmu-built ejectors, each in its own process: every exit code as expected
stress-foreign: $(STAMP) $(FMUS) pyc
	$(VPY) benchmarks/stress_foreign_fmu.py $(ARGS)

# subset simulation against plain Monte Carlo at p ~ 1e-2; the boundary search against a dense grid
bench-probabilistic: $(STAMP) $(FMUS) pyc
	$(VPY) benchmarks/bench_rare_event.py
	$(VPY) benchmarks/bench_boundary.py

clean:
	rm -rf fmus/build fmus/*.fmu runs .pytest_cache
	find orchestrator fmus tests benchmarks -name __pycache__ -prune -exec rm -rf {} +
