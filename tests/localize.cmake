# Tests of localizer/ and the evaluation (tools/mmm_eval.h).
mmm_add_test(test_mcl SOURCES test_mcl.c LIBS mmm_localizer LABELS unit)
mmm_add_test(test_eval SOURCES test_eval.c LIBS mmm_evallib LABELS unit)
mmm_add_test(test_vpc SOURCES test_vpc.c LIBS mmm_localizer mmm_vocabfile mmm_shim_cv LABELS unit)
mmm_add_test(test_localizer SOURCES test_localizer.c LIBS mmm_localizer mmm_shim_cv mmm::lcm LABELS unit)
add_dependencies(test_localizer mmm-localize)
