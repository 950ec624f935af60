# Hardening fuzz targets (tools/fuzz.sh runs them): the mapper's CAMERA/POSE/BOXES intake,
# the importers' CSV and NCLT track readers, the plain graph reader, the MMM_EDGES log reader,
# the localizer's CAMERA/POSE intake.
# Included from tests/fuzz.cmake inside if(MMM_FUZZ), so mmm_add_fuzz exists.
mmm_add_fuzz(mapper mmm_mapper)
mmm_add_fuzz(csv mmm_import)
target_include_directories(fuzz_csv PRIVATE ${PROJECT_SOURCE_DIR}/tools)
mmm_add_fuzz(nclt mmm_import m)
target_include_directories(fuzz_nclt PRIVATE ${PROJECT_SOURCE_DIR}/tools)
mmm_add_fuzz(mcplain mmm_solver m)
mmm_add_fuzz(edgelog mmm_offline)
# the localizer's CAMERA/POSE intake as mmm-localize drives it, on the hand-made test map
mmm_add_fuzz(localizer mmm_localizer mmm_mapfile mmm_shim_cv mmm_core m)
target_include_directories(fuzz_localizer PRIVATE ${PROJECT_SOURCE_DIR}/tests)
# memfd_create through syscall() (tests/fuzz/mmm_fuzz_file.h)
foreach(t csv nclt mcplain edgelog)
  target_compile_definitions(fuzz_${t} PRIVATE _GNU_SOURCE)
endforeach()
