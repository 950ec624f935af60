# Corrupt offline files (map files, camera/query logs) given to the real mmm-localize and
# mmm-eval binaries (tests/test_offline_files_loc.c; map from tests/mmm_loc_fixture.h).
mmm_add_test(test_offline_files_loc SOURCES test_offline_files_loc.c
             LIBS mmm_core mmm_mapfile mmm_shim_cv mmm_msg mmm::lcm m LABELS unit TIMEOUT 120)
add_dependencies(test_offline_files_loc mmm-localize mmm-eval)
