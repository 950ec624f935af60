# Hostile streams played into the real mmm-mapper and mmm-localize binaries
# (tests/test_hostile.c; the localizer's map is built by tests/mmm_loc_fixture.h).
mmm_add_test(test_hostile SOURCES test_hostile.c
             LIBS mmm_core mmm_mapfile mmm_shim_cv mmm_msg mmm::lcm m LABELS unit TIMEOUT 300)
add_dependencies(test_hostile mmm-mapper mmm-localize)
# Corrupt offline files given to the real mmm-segment binary (tests/test_offline_files.c).
mmm_add_test(test_offline_files SOURCES test_offline_files.c LIBS mmm_msg mmm::lcm
             LABELS unit TIMEOUT 120)
add_dependencies(test_offline_files mmm-segment)
