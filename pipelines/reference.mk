# The paper's reference problem (data/cases/reference): deposit + scrape one 50 µm layer on a 0.6 x 0.3 mm
# substrate, then scan the single track of reference.gcode. Outputs in runs/reference/:
#   scanned.vtkhdf, report.json     the paper's model: spot radius R = 60 µm, no evaporation (reference.toml)
#   scanned_evaporation.vtkhdf ...  the same with evaporation and radiation from the surface
#   scanned_R30um.vtkhdf ...        "spot size 0.06 mm" read as the diameter (reference-diameter; no evaporation)
#   summary.csv                     the maximum temperature of each beside the paper's ~5,000 K
.PHONY: reference-run reference-diameter-run reference-radius-run
REF_DIR  := runs/reference
REF_CASE := $(HERE)data/cases/reference
REF_SCAN  = $(BIN)/lpbf-scan $(REF_DIR)/scraped.vtkhdf --gcode $(REF_CASE)/reference.gcode --config $(REF_CASE)/reference.toml

reference-run: $(REF_DIR)/summary.csv $(REF_DIR)/max_temperature.png
reference-diameter-run: $(REF_DIR)/scanned_R30um.vtkhdf
reference-radius-run: reference-run

$(REF_DIR)/bed.vtkhdf: $(REF_CASE)/reference.toml $(BIN)/lpbf-deposit
	@mkdir -p $(REF_DIR)
	$(BIN)/lpbf-deposit -o $@ --config $(REF_CASE)/reference.toml --report $(REF_DIR)/deposit.json

$(REF_DIR)/scraped.vtkhdf: $(REF_DIR)/bed.vtkhdf $(BIN)/lpbf-scrape
	$(BIN)/lpbf-scrape $< -o $@ --config $(REF_CASE)/reference.toml

$(REF_DIR)/scanned.vtkhdf $(REF_DIR)/report.json $(REF_DIR)/surface.png &: $(REF_DIR)/scraped.vtkhdf \
		$(REF_CASE)/reference.gcode $(REF_CASE)/reference.toml $(BIN)/lpbf-scan
	$(REF_SCAN) -o $(REF_DIR)/scanned.vtkhdf --report $(REF_DIR)/report.json --png $(REF_DIR)/surface.png \
		--snapshot-every 0.5ms

$(REF_DIR)/scanned_evaporation.vtkhdf $(REF_DIR)/report_evaporation.json &: $(REF_DIR)/scraped.vtkhdf \
		$(REF_CASE)/reference.gcode $(REF_CASE)/reference.toml $(BIN)/lpbf-scan
	$(REF_SCAN) --evaporation on -o $(REF_DIR)/scanned_evaporation.vtkhdf --report $(REF_DIR)/report_evaporation.json \
		--png $(REF_DIR)/surface_evaporation.png

$(REF_DIR)/scanned_R30um.vtkhdf $(REF_DIR)/report_R30um.json &: $(REF_DIR)/scraped.vtkhdf \
		$(REF_CASE)/reference.gcode $(REF_CASE)/reference.toml $(BIN)/lpbf-scan
	$(REF_SCAN) --spot-diameter 60um -o $(REF_DIR)/scanned_R30um.vtkhdf --report $(REF_DIR)/report_R30um.json \
		--png $(REF_DIR)/surface_R30um.png

$(REF_DIR)/summary.csv: $(REF_DIR)/report.json $(REF_DIR)/report_evaporation.json $(REF_DIR)/report_R30um.json \
		$(HERE)pipelines/reference_summary.py
	/usr/bin/python3 $(HERE)pipelines/reference_summary.py $(REF_DIR) $@

$(REF_DIR)/observables.csv: $(REF_DIR)/scanned.vtkhdf $(HERE)pipelines/scan_observables.py
	/usr/bin/python3 $(HERE)pipelines/scan_observables.py $< $@

$(REF_DIR)/max_temperature.png: $(REF_DIR)/observables.csv $(HERE)pipelines/scan_observables.gp
	gnuplot -e "csv='$<'; out='$@'" $(HERE)pipelines/scan_observables.gp
