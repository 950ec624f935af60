# Tests of mapper/ (KLT, boxes, edges, the whole mapper, the udpm replay) and the nm check.
mmm_add_test(test_klt SOURCES test_klt.c LIBS mmm_mapper LABELS unit TIMEOUT 300)
mmm_add_test(test_box SOURCES test_box.c LIBS mmm_mapper LABELS unit TIMEOUT 300)
mmm_add_test(test_edges SOURCES test_edges.c LIBS mmm_mapper LABELS unit)
mmm_add_test(test_mapper SOURCES test_mapper.c LIBS mmm_mapper mmm::lcm LABELS unit TIMEOUT 600)
# Allocation counting: every call of the shim is wrapped so mallocs inside OpenCV are told
# apart from mallocs of our own code (see test_mapper.c).
target_link_options(test_mapper PRIVATE
  -Wl,--wrap=mmm_cv_klt_push -Wl,--wrap=mmm_cv_klt_track -Wl,--wrap=mmm_cv_klt_detect
  -Wl,--wrap=mmm_cv_decode -Wl,--wrap=mmm_cv_probe -Wl,--wrap=mmm_cv_convert
  -Wl,--wrap=mmm_cv_dnn_detect)
mmm_add_test(test_mapper_replay SOURCES test_mapper_replay.c LIBS mmm_mapper mmm::lcm
             LABELS replay TIMEOUT 900)
add_dependencies(test_mapper_replay mmm-mapper)

# CI check: the fixed-memory libraries never call the heap (STYLE 3).
add_test(NAME test_mapper_nm_no_heap
         COMMAND ${PROJECT_SOURCE_DIR}/tools/check_nm.sh
                 $<TARGET_FILE:mmm_mapper> $<TARGET_FILE:mmm_core>
                 $<TARGET_FILE:mmm_localizer>)
set_tests_properties(test_mapper_nm_no_heap PROPERTIES LABELS unit)
