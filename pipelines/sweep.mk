# Laser-parameter sweep (the counterparts of Leclerc & Chams 2022, Figs. 3 and 4): the first layer of the default
# print, deposited and scraped once, scanned at several powers (at the print's speed) and several speeds (at its
# power). Every scan is its own target, so `make -f Makefile.workflow -j2 sweep` runs them in parallel.
# Outputs: runs/sweep/summary.csv (power_W,speed_m_per_s,max_temperature_K) and the two figures.
.PHONY: sweep-run
SWEEP_RUN    ?= runs/sweep
SWEEP_POWERS ?= 100 150 200 250 300
SWEEP_SPEEDS ?= 0.25 0.5 1 2
SWEEP_POWER  ?= 200
SWEEP_SPEED  ?= 0.5
SWEEP_POINTS := $(foreach p,$(SWEEP_POWERS),P$(p)_V$(SWEEP_SPEED)) \
                $(foreach v,$(SWEEP_SPEEDS),P$(SWEEP_POWER)_V$(v))
SWEEP_POINTS := $(sort $(SWEEP_POINTS))

sweep-run: $(SWEEP_RUN)/summary.csv

$(SWEEP_RUN)/.dir:
	mkdir -p $(@D) && touch $@

$(SWEEP_RUN)/part.gcode: $(PRINT_PART) $(PRINT_CONFIG) $(BIN)/lpbf-slice | $(SWEEP_RUN)/.dir
	$(BIN)/lpbf-slice $(PRINT_PART) --config $(PRINT_CONFIG) -o $@ --quiet

$(SWEEP_RUN)/L1.deposited.vtkhdf: $(PRINT_CONFIG) $(BIN)/lpbf-deposit | $(SWEEP_RUN)/.dir
	$(BIN)/lpbf-deposit --config $(PRINT_CONFIG) --seed $(PRINT_SEED) -o $@ --quiet

$(SWEEP_RUN)/L1.scraped.vtkhdf: $(SWEEP_RUN)/L1.deposited.vtkhdf $(PRINT_CONFIG) $(BIN)/lpbf-scrape
	$(BIN)/lpbf-scrape $< --config $(PRINT_CONFIG) -o $@ --quiet

# P<watts>_V<m/s>: one scan of layer 1 with the power and speed overridden.
sweep_power = $(patsubst P%,%,$(word 1,$(subst _, ,$(1))))
sweep_speed = $(patsubst V%,%,$(word 2,$(subst _, ,$(1))))
define SWEEP_POINT
$(SWEEP_RUN)/$(1).vtkhdf $(SWEEP_RUN)/$(1).json &: $(SWEEP_RUN)/L1.scraped.vtkhdf $(SWEEP_RUN)/part.gcode \
		$(PRINT_CONFIG) $(BIN)/lpbf-scan
	$(BIN)/lpbf-scan $(SWEEP_RUN)/L1.scraped.vtkhdf --gcode $(SWEEP_RUN)/part.gcode --layer 1 --config $(PRINT_CONFIG) \
		--power $(call sweep_power,$(1))W --speed $(call sweep_speed,$(1))m/s -o $(SWEEP_RUN)/$(1).vtkhdf \
		--report $(SWEEP_RUN)/$(1).json --quiet
endef
$(foreach pt,$(SWEEP_POINTS),$(eval $(call SWEEP_POINT,$(pt))))

$(SWEEP_RUN)/summary.csv: $(foreach pt,$(SWEEP_POINTS),$(SWEEP_RUN)/$(pt).json) $(HERE)pipelines/sweep_summary.py \
		$(HERE)pipelines/sweep.gp
	/usr/bin/python3 $(HERE)pipelines/sweep_summary.py $(SWEEP_RUN) $(SWEEP_POWER) $(SWEEP_SPEED) $(SWEEP_POINTS)
