# Test harness: one cmocka executable and one add_test per tests/test_<module>.c.
# Each area keeps its tests in tests/<area>.cmake, included below.
add_library(mmm_test_util STATIC mmm_test.c)
target_include_directories(mmm_test_util PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_test_util PUBLIC PkgConfig::CMOCKA m)
target_compile_definitions(mmm_test_util PUBLIC
  MMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MMM_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
mmm_warnings(mmm_test_util)

# mmm_add_test(<name> SOURCES <files> [LIBS <targets>] [LABELS <labels>] [TIMEOUT <s>])
function(mmm_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE mmm_test_util ${T_LIBS})
  mmm_warnings(${name})
  add_test(NAME ${name} COMMAND ${name})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT}
    ENVIRONMENT "CMOCKA_MESSAGE_OUTPUT=STDOUT")
  if(T_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}")
  endif()
endfunction()

file(GLOB MMM_TEST_AREAS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(area ${MMM_TEST_AREAS})
  include(${area})
endforeach()
