# Tests of the CNN descriptor (common/shim cnn block) and the cnn / mmm-cnn classifiers.
mmm_add_test(test_cnn SOURCES test_cnn.c LIBS mmm_cnntool mmm_localizer mmm_mapfile mmm_shim_cv
             mmm_core mmm::lcm LABELS unit TIMEOUT 600)
# test_cnn runs mmm-cnnproto on a crafted map and log
add_dependencies(test_cnn mmm-cnnproto)
