# Tests of the CNN descriptor (common/shim cnn block) and the cnn / mmm-cnn classifiers.
mmm_add_test(test_cnn SOURCES test_cnn.c LIBS mmm_localizer mmm_mapfile mmm_shim_cv mmm_core
             LABELS unit TIMEOUT 600)
