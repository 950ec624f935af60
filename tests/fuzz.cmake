# libFuzzer targets (tests/fuzz/fuzz_<target>.c), built only with -DMMM_FUZZ=ON and clang;
# tools/fuzz.sh builds and runs them for a bounded time over the seed corpora in
# tests/fuzz/corpus/<target>/.
if(MMM_FUZZ)
  function(mmm_add_fuzz name)
    add_executable(fuzz_${name} fuzz/fuzz_${name}.c)
    target_link_libraries(fuzz_${name} PRIVATE ${ARGN})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    mmm_warnings(fuzz_${name})
  endfunction()
  mmm_add_fuzz(camview mmm_core)
  mmm_add_fuzz(map mmm_mapfile)
  file(GLOB MMM_FUZZ_AREAS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/*.cmake)
  foreach(area ${MMM_FUZZ_AREAS})
    include(${area})
  endforeach()
endif()
