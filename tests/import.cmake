# Importer tests: run the built mmm-import and read the logs back; replay over LCM udpm
# inside a private network namespace.
mmm_add_test(test_import SOURCES test_import.c LIBS mmm_import mmm_shim_cv mmm_core
             LABELS unit TIMEOUT 300)
add_dependencies(test_import mmm-import)
target_link_libraries(test_import PRIVATE mmm::lcm)

mmm_add_test(test_replay SOURCES test_replay.c LIBS mmm_shim_cv mmm_core
             LABELS replay TIMEOUT 300)
add_dependencies(test_replay mmm-import)
target_link_libraries(test_replay PRIVATE mmm::lcm)
