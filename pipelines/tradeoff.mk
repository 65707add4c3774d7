# The trade-off atlas (docs/validation/tradeoff.md): speed against accuracy, measured, into docs/figures/ (each PNG
# with its CSV beside it).
#   stability_thermal   energy and maximum-temperature error of explicit / implicit x enthalpy / apparent heat
#                       capacity against dt / dt_crit, past where each fails (build/bin/stability_map)
#   stability_dem       DEM largest overlap and kinetic energy against dt / dt_Rayleigh and the softened modulus
#   tradeoff_deposition  packing, coordination and roughness of the deposited layer against cost: DEM at three
#                       softened moduli x three steps, the geometric method, the Yade layer as a reference
#   growth              the scan's time per mm against the bed's size (full, active region; build/bin/scan_scaling)
#                       and each stage's time against the layer of the default print (PRINT_RUN's reports: the
#                       print runs first when it has not)
#   tradeoff_thermal_<row>  error (against the finest run and the measured track) against wall time, over particle
#                       resolutions (~1,000 to ~250,000 particles) and method choices, Pareto front marked
# Variables: TRADEOFF_RUN (stage files and reports, default runs/tradeoff), TRADEOFF_FIGURES (docs/figures).
# Runs are cached by their reports in TRADEOFF_RUN: `make clean` (or removing it) regenerates from nothing.
.PHONY: tradeoff-run
TRADEOFF_RUN ?= runs/tradeoff
TRADEOFF_FIGURES ?= docs/figures
TRADEOFF_PY := /usr/bin/python3 pipelines/tradeoff.py

tradeoff-run: $(TRADEOFF_RUN)/stability.done $(TRADEOFF_RUN)/thermal.done $(TRADEOFF_RUN)/deposition.done \
		$(TRADEOFF_RUN)/growth.done

$(TRADEOFF_RUN)/stability.done: $(BIN)/stability_map pipelines/tradeoff.py pipelines/tradeoff.gp
	$(TRADEOFF_PY) stability $(TRADEOFF_RUN) $(TRADEOFF_FIGURES)
	touch $@

$(TRADEOFF_RUN)/thermal.done: $(BIN)/lpbf-deposit $(BIN)/lpbf-scrape $(BIN)/lpbf-scan pipelines/tradeoff.py \
		pipelines/tradeoff.gp data/cases/tradeoff/tradeoff.toml data/cases/tracks/calibration.toml
	$(TRADEOFF_PY) thermal $(TRADEOFF_RUN) $(TRADEOFF_FIGURES)
	touch $@

$(TRADEOFF_RUN)/deposition.done: $(BIN)/lpbf-deposit $(BIN)/lpbf-scrape pipelines/tradeoff.py pipelines/tradeoff.gp
	$(TRADEOFF_PY) deposition $(TRADEOFF_RUN) $(TRADEOFF_FIGURES)
	touch $@

$(TRADEOFF_RUN)/growth.done: $(BIN)/scan_scaling $(PRINT_RUN)/report.json pipelines/tradeoff.py pipelines/tradeoff.gp
	$(TRADEOFF_PY) growth $(TRADEOFF_RUN) $(TRADEOFF_FIGURES) $(PRINT_RUN)
	touch $@
