# The layer-by-layer print (Leclerc & Chams 2022, steps 1-6): slice the part once; for each layer
# deposit -> scrape -> scan (that layer of the G-code) -> cool; then extract the part, and the report and figures.
# Variables (override on the command line):
#   PRINT_CASE    the case directory: print.toml (parameters) and the part   (default data/cases/print)
#   PRINT_PART    the STL                                                    (default data/parts/cube-1x1x0.6mm.stl)
#   PRINT_RUN     the output directory                                       (default runs/print)
#   PRINT_LAYERS  number of layers                                           (default 6)
#   PRINT_METHOD  deposition method: geometric | dem                         (default geometric, or the preset's)
#   PRINT_FIDELITY fast | balanced | reference: lpbf-deposit, lpbf-scan and lpbf-cool run with --fidelity, which
#                 fills in what print.toml (and PRINT_METHOD) leave open (docs/validation/tradeoff.md, section 4;
#                 default none: print.toml and the tools' defaults)
#   PRINT_SEED    random seed of the first layer (layer k uses seed + k - 1)  (default 1)
#   PRINT_SCRAPER the scraping program (any program with lpbf-scrape's command line that honours the file
#                 schema, e.g. pipelines/examples/scrape.py)                 (default build/bin/lpbf-scrape)
#   PRINT_STRESS  run the stress stage after each layer's cooling: yes | no   (default yes)
#   PRINT_PROGRESS one progress line (stage, layer k of n, elapsed, estimated time left): yes | no
#                 (default yes; no under make -s)
#   PRINT_VERBOSE echo each stage's command line: yes | no                    (default no)
#   PRINT_RESUME  an interrupted stage continues from the checkpoint it left (--resume of deposit, scan, cool and
#                 stress) instead of starting again: yes | no                 (default no: a checkpoint of another
#                 build or parameters would stop the print; the stage that was running reruns from its input)
#   PRINT_JOBS    stages at a time when `make -f Makefile.workflow print` runs this (a layer's stress beside the
#                 next layer's stages; read by Makefile.workflow, not here; a make -jN of yours wins)    (default 2)
# Every intermediate is kept: L<k>.deposited, L<k>.scraped, L<k>.scanned, L<k>.cooled, L<k>.stressed (.vtkhdf +
# .json; the stress profile as L<k>.stress.csv), and part.stressed: the part cooled to 293 K and cut from the plate.
.PHONY: print-run
PRINT_CASE   ?= $(HERE)data/cases/print
PRINT_PART   ?= $(HERE)data/parts/cube-1x1x0.6mm.stl
PRINT_RUN    ?= runs/print
PRINT_LAYERS ?= 6
PRINT_FIDELITY ?=
PRINT_METHOD ?= $(if $(PRINT_FIDELITY),,geometric)
PRINT_SEED   ?= 1
PRINT_SCRAPER ?= $(BIN)/lpbf-scrape
PRINT_STRESS ?= yes
PRINT_PROGRESS ?= $(if $(findstring s,$(firstword -$(MAKEFLAGS))),no,yes)
PRINT_VERBOSE ?= no
PRINT_RESUME ?= no
PRINT_CONFIG := $(PRINT_CASE)/print.toml
PRINT_K      := $(shell seq 1 $(PRINT_LAYERS))

# The progress line (pipelines/progress.sh): the tools run --quiet, so it is the only thing that updates.
Q := $(if $(filter yes,$(PRINT_VERBOSE)),,@)
print_resume := $(if $(filter yes,$(PRINT_RESUME)),--resume)
print_fidelity := $(if $(PRINT_FIDELITY),--fidelity $(PRINT_FIDELITY))
# Stages in print order: 1 slicing; layer k's deposit, scrape, scan, cool (, stress) from 2 + (k-1) S, S stages a
# layer; then the part's extraction (the finished part's stress comes with the last layer's).
PRINT_T0 := $(shell date +%s)
PRINT_S := $(if $(filter yes,$(PRINT_STRESS)),5,4)
PRINT_TOTAL := $(shell expr 2 + $(PRINT_LAYERS) \* $(PRINT_S))
print_stage = $(shell expr 2 + \( $(1) - 1 \) \* $(PRINT_S) + $(2))
# $(call print_progress,STAGE,WHAT)
print_progress = $(if $(filter yes,$(PRINT_PROGRESS)),@sh $(HERE)pipelines/progress.sh $(PRINT_RUN) $(PRINT_T0) $(1) \
	$(PRINT_TOTAL) $(2),@:)

print-run: $(PRINT_RUN)/report.json

$(PRINT_RUN)/.dir:
	mkdir -p $(@D) && touch $@

$(PRINT_RUN)/part.gcode $(PRINT_RUN)/part.cli $(PRINT_RUN)/slice.json &: $(PRINT_PART) $(PRINT_CONFIG) \
		$(BIN)/lpbf-slice | $(PRINT_RUN)/.dir
	$(call print_progress,1,slicing)
	$(Q)$(BIN)/lpbf-slice $(PRINT_PART) --config $(PRINT_CONFIG) -o $(PRINT_RUN)/part.gcode --cli $(PRINT_RUN)/part.cli \
		--scan $(PRINT_RUN)/part.scan.vtkhdf --report $(PRINT_RUN)/slice.json --quiet

# The floor of layer k: nothing for layer 1 (a fresh substrate), the cooled bed of layer k-1 after.
print_floor = $(if $(filter 1,$(1)),,$(PRINT_RUN)/L$(shell expr $(1) - 1).cooled.vtkhdf)

define PRINT_LAYER
$(PRINT_RUN)/L$(1).deposited.vtkhdf $(PRINT_RUN)/L$(1).deposited.json &: $(call print_floor,$(1)) $(PRINT_CONFIG) \
		$(BIN)/lpbf-deposit | $(PRINT_RUN)/.dir
	$(call print_progress,$(call print_stage,$(1),0),layer $(1)/$(PRINT_LAYERS) deposit)
	$(Q)$(BIN)/lpbf-deposit $(call print_floor,$(1)) --config $(PRINT_CONFIG) $(if $(PRINT_METHOD),--method $(PRINT_METHOD)) \
		$(print_fidelity) $(print_resume) \
		--seed $(shell expr $(PRINT_SEED) + $(1) - 1) -o $(PRINT_RUN)/L$(1).deposited.vtkhdf \
		--report $(PRINT_RUN)/L$(1).deposited.json --quiet

$(PRINT_RUN)/L$(1).scraped.vtkhdf $(PRINT_RUN)/L$(1).scraped.json &: $(PRINT_RUN)/L$(1).deposited.vtkhdf \
		$(PRINT_CONFIG) $(PRINT_SCRAPER)
	$(call print_progress,$(call print_stage,$(1),1),layer $(1)/$(PRINT_LAYERS) scrape)
	$(Q)$(PRINT_SCRAPER) $$< --config $(PRINT_CONFIG) -o $(PRINT_RUN)/L$(1).scraped.vtkhdf \
		--report $(PRINT_RUN)/L$(1).scraped.json --quiet

$(PRINT_RUN)/L$(1).scanned.vtkhdf $(PRINT_RUN)/L$(1).scanned.json $(PRINT_RUN)/L$(1).surface.png &: \
		$(PRINT_RUN)/L$(1).scraped.vtkhdf $(PRINT_RUN)/part.gcode $(PRINT_CONFIG) $(BIN)/lpbf-scan
	$(call print_progress,$(call print_stage,$(1),2),layer $(1)/$(PRINT_LAYERS) scan)
	$(Q)$(BIN)/lpbf-scan $$< --gcode $(PRINT_RUN)/part.gcode --layer $(1) --config $(PRINT_CONFIG) $(print_fidelity) $(print_resume) \
		-o $(PRINT_RUN)/L$(1).scanned.vtkhdf --report $(PRINT_RUN)/L$(1).scanned.json \
		--png $(PRINT_RUN)/L$(1).surface.png --quiet

$(PRINT_RUN)/L$(1).cooled.vtkhdf $(PRINT_RUN)/L$(1).cooled.json &: $(PRINT_RUN)/L$(1).scanned.vtkhdf \
		$(PRINT_CONFIG) $(BIN)/lpbf-cool
	$(call print_progress,$(call print_stage,$(1),3),layer $(1)/$(PRINT_LAYERS) cool)
	$(Q)$(BIN)/lpbf-cool $$< --config $(PRINT_CONFIG) $(print_fidelity) $(print_resume) -o $(PRINT_RUN)/L$(1).cooled.vtkhdf \
		--report $(PRINT_RUN)/L$(1).cooled.json --quiet

# The stress after layer k's cooling, carrying layer k-1's state forward. The last layer's run also makes the
# finished part: its state cooled on the plate to 293 K, then cut from it (lpbf-stress --part: what a second run
# with --previous L<n>.stressed.vtkhdf --temperature 293K --release gives, the clamped stiffness factorised once).
$(PRINT_RUN)/L$(1).stressed.vtkhdf $(PRINT_RUN)/L$(1).stressed.json $(PRINT_RUN)/L$(1).stress.csv $(call print_part,$(1)) &: \
		$(PRINT_RUN)/L$(1).cooled.vtkhdf $(call print_stress_floor,$(1)) $(PRINT_CONFIG) $(BIN)/lpbf-stress
	$(call print_progress,$(call print_stage,$(1),4),layer $(1)/$(PRINT_LAYERS) stress$(if $(call print_part,$(1)), and the part at 293 K released from the plate))
	$(Q)$(BIN)/lpbf-stress $$< --config $(PRINT_CONFIG) $(if $(call print_stress_floor,$(1)),--previous $(call print_stress_floor,$(1))) $(print_resume) \
		-o $(PRINT_RUN)/L$(1).stressed.vtkhdf --report $(PRINT_RUN)/L$(1).stressed.json \
		--profile $(PRINT_RUN)/L$(1).stress.csv $(if $(call print_part,$(1)),--part $(PRINT_RUN)/part.stressed.vtkhdf \
		--part-report $(PRINT_RUN)/part.stressed.json --part-profile $(PRINT_RUN)/part.stress.csv --part-temperature 293K) --quiet
endef
# The finished part's files, made by the last layer's stress run.
print_part = $(if $(filter $(PRINT_LAYERS),$(1)),$(PRINT_RUN)/part.stressed.vtkhdf $(PRINT_RUN)/part.stressed.json $(PRINT_RUN)/part.stress.csv)
print_stress_floor = $(if $(filter 1,$(1)),,$(PRINT_RUN)/L$(shell expr $(1) - 1).stressed.vtkhdf)
$(foreach k,$(PRINT_K),$(eval $(call PRINT_LAYER,$(k))))

PRINT_LAST := $(PRINT_RUN)/L$(PRINT_LAYERS).cooled.vtkhdf

$(PRINT_RUN)/part.vtkhdf $(PRINT_RUN)/part.json $(PRINT_RUN)/part.stl &: $(PRINT_LAST) $(PRINT_PART) \
		$(PRINT_CONFIG) $(BIN)/lpbf-extract
	$(call print_progress,$(call print_stage,$(PRINT_LAYERS),$(PRINT_S)),part extraction)
	$(Q)$(BIN)/lpbf-extract $(PRINT_LAST) --stl $(PRINT_PART) --config $(PRINT_CONFIG) -o $(PRINT_RUN)/part.vtkhdf \
		--surface $(PRINT_RUN)/part.stl --report $(PRINT_RUN)/part.json --quiet

PRINT_STRESS_LAYERS := $(if $(filter yes,$(PRINT_STRESS)),$(foreach k,$(PRINT_K),$(PRINT_RUN)/L$(k).stressed.json))
PRINT_STRESS_PART := $(if $(filter yes,$(PRINT_STRESS)),$(PRINT_RUN)/part.stressed.json)

# The print's report and figures (CSV beside each PNG), from the stage files and their reports. The stress files
# come first so that make runs each layer's stress right after its cooling (the progress line's order).
$(PRINT_RUN)/report.json: $(PRINT_STRESS_LAYERS) $(PRINT_RUN)/part.vtkhdf $(PRINT_RUN)/part.json $(PRINT_STRESS_PART) \
		$(PRINT_RUN)/slice.json \
		$(foreach k,$(PRINT_K),$(PRINT_RUN)/L$(k).cooled.vtkhdf $(PRINT_RUN)/L$(k).scanned.json) \
		$(HERE)pipelines/print_report.py $(HERE)pipelines/plots.gp
	$(if $(filter yes,$(PRINT_PROGRESS)),@sh $(HERE)pipelines/progress.sh --done $(PRINT_RUN) $(PRINT_T0))
	$(Q)/usr/bin/python3 $(HERE)pipelines/print_report.py $(PRINT_RUN) $(PRINT_LAYERS)
