# Hardening fuzz targets (tools/fuzz.sh runs them): the mapper's CAMERA/POSE/BOXES intake,
# the importers' CSV and NCLT track readers, the plain graph reader, the MMM_EDGES log reader.
# Included from tests/fuzz.cmake inside if(MMM_FUZZ), so mmm_add_fuzz exists.
mmm_add_fuzz(mapper mmm_mapper)
mmm_add_fuzz(csv mmm_import)
target_include_directories(fuzz_csv PRIVATE ${PROJECT_SOURCE_DIR}/tools)
mmm_add_fuzz(nclt mmm_import m)
target_include_directories(fuzz_nclt PRIVATE ${PROJECT_SOURCE_DIR}/tools)
mmm_add_fuzz(mcplain mmm_solver m)
mmm_add_fuzz(edgelog mmm_offline)
# memfd_create through syscall() (tests/fuzz/mmm_fuzz_file.h)
foreach(t csv nclt mcplain edgelog)
  target_compile_definitions(fuzz_${t} PRIVATE _GNU_SOURCE)
endforeach()
