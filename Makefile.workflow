# lpbf print workflows, driven by Make.
#   make -f Makefile.workflow            the default print (a small cube; runs/print/)
#   make -f Makefile.workflow test       build, then the test suite (ctest, without the slow `validation` label)
#   make -f Makefile.workflow deps       install the Debian packages (idempotent; root)
#   make -f Makefile.workflow build      configure + build (Release) into build/
#   make -f Makefile.workflow sweep      maximum temperature against laser power and scan speed (make -j)
#   make -f Makefile.workflow reference  the paper's reference problem (a single track, 45 W; R = 60 µm, with and
#                                        without evaporation)
#   make -f Makefile.workflow validation the slow validation tests
#   make -f Makefile.workflow sanitize   the test suite under AddressSanitizer and UndefinedBehaviorSanitizer (build-asan/)
#   make -f Makefile.workflow tradeoff   the trade-off atlas (speed against accuracy) -> docs/figures/
#   make -f Makefile.workflow clean      remove runs/ (distclean: also build/)
# Stages are separate programs in build/bin that exchange HDF5 stage files; pipelines/*.mk hold the rules.
.DEFAULT_GOAL := print
.DELETE_ON_ERROR:
.SECONDARY:
.PHONY: deps build test validation sanitize clean distclean

BUILD ?= build
BIN   := $(BUILD)/bin
JOBS  ?= 2
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

deps:
	bash scripts/install-deps.sh

build:
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -LE validation -j$(JOBS) --timeout 600

validation: build
	cd $(BUILD) && ctest --output-on-failure -L validation --timeout 3000

# The same suite built with ASan + UBSan (any undefined behaviour aborts; leaks are reported): 18 min to build and
# 1 min to run on the 2-core box. CI runs it after the README's test command.
SANITIZE_FLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
sanitize:
	cmake -S . -B $(BUILD)-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$(SANITIZE_FLAGS)" \
		-DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
	cmake --build $(BUILD)-asan -j$(JOBS)
	cd $(BUILD)-asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
		ctest --output-on-failure -LE validation -j$(JOBS) --timeout 1800


# Every run rule lives in pipelines/*.mk and depends on the tool binaries it uses, so a rebuilt tool re-runs
# what follows it. Each workflow builds first, then runs in a sub-make that sees the fresh binaries:
#   print        the default print (pipelines/print.mk)          -> runs/print/
#   sweep        max temperature vs power and speed (sweep.mk)   -> runs/sweep/summary.csv (make -j safe)
#   reference    the paper's reference problem (reference.mk)    -> runs/reference/
#   reference-diameter the same with the spot size read as a diameter (R = 30 µm)
#   tracks       single tracks against measured melt pools (tracks.mk; make -j) -> runs/tracks/ (tracks-calibrate first)
#   stress-validation the stress stage against closed forms and CalculiX (stress.mk) -> runs/stress-validation/
#   tradeoff     the trade-off atlas: stability map, cost against error (tradeoff.mk) -> docs/figures/
WORKFLOWS := print sweep reference reference-radius reference-diameter tracks stress-validation tradeoff
.PHONY: $(WORKFLOWS)
$(WORKFLOWS): build
	$(MAKE) -f $(firstword $(MAKEFILE_LIST)) $@-run

-include $(wildcard pipelines/*.mk)

clean:
	rm -rf runs

distclean: clean
	rm -rf $(BUILD) $(BUILD)-asan
