# Tests of the ORB extractor with photometric preprocessing (common/shim orbpre block).
mmm_add_test(test_orbpre SOURCES test_orbpre.c LIBS mmm_loctool mmm_localizer mmm_shim_cv LABELS unit)
add_dependencies(test_orbpre mmm-segment mmm-eval mmm-vocab mmm-localize)
