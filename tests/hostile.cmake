# Hostile streams played into the real mmm-mapper binary (tests/test_hostile.c).
mmm_add_test(test_hostile SOURCES test_hostile.c LIBS mmm_core mmm_msg mmm::lcm m LABELS unit TIMEOUT 300)
add_dependencies(test_hostile mmm-mapper)
