# The stress stage's validation (tests/validation/stress_validation_test.cpp, docs/validation/stress.md): the
# bonded-particle model against closed forms (clamped and free bars, Timoshenko's bilayer, tensile E, ν and
# plateau on packings it was not calibrated on) and against CalculiX on a clamped block.
#   make -f Makefile.workflow stress-validation   -> runs/stress-validation/report.json, figures and CSV
STRESS_VALIDATION_RUN ?= runs/stress-validation
.PHONY: stress-validation-run
stress-validation-run: $(BIN)/test_validation
	mkdir -p $(STRESS_VALIDATION_RUN)
	rm -f $(STRESS_VALIDATION_RUN)/metrics.json
	LPBF_STRESS_REPORT=$(abspath $(STRESS_VALIDATION_RUN))/metrics.json $(BIN)/test_validation \
		--gtest_filter='StressValidation.*' --gtest_brief=1 || echo "stress-validation: some comparisons missed (see report.json)"
	/usr/bin/python3 pipelines/stress_validation_report.py $(STRESS_VALIDATION_RUN)
