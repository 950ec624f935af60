cmake_minimum_required(VERSION 3.16)
project(mmm VERSION 0.1.0 LANGUAGES C CXX)

include(CTest)
include(GNUInstallDirs)

option(MMM_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(MMM_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)
option(MMM_WERROR "Treat warnings in our code as errors" ON)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

if(MMM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(MMM_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MMM_FUZZ needs clang: configure with CC=clang CXX=clang++")
  endif()
  # UBSan does not recover: any report stops the fuzzer and is a finding (tools/fuzz.sh)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings for our own code (never for generated LCM code).
# Also sets POSIX.1-2008 visibility, since C_EXTENSIONS is OFF.
function(mmm_warnings tgt)
  target_compile_definitions(${tgt} PRIVATE _POSIX_C_SOURCE=200809L)
  target_compile_options(${tgt} PRIVATE
    $<$<COMPILE_LANGUAGE:C>:-Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes -Wmissing-prototypes>
    $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wshadow>)
  if(MMM_WERROR)
    target_compile_options(${tgt} PRIVATE -Werror)
  endif()
endfunction()

# --- dependencies -------------------------------------------------------------------------
find_package(Threads REQUIRED)
find_path(LCM_INCLUDE_DIR lcm/lcm.h REQUIRED)
find_library(LCM_LIBRARY lcm REQUIRED)
find_program(LCM_GEN lcm-gen REQUIRED)
add_library(mmm_lcm_dep INTERFACE)
target_include_directories(mmm_lcm_dep INTERFACE ${LCM_INCLUDE_DIR})
target_link_libraries(mmm_lcm_dep INTERFACE ${LCM_LIBRARY})
add_library(mmm::lcm ALIAS mmm_lcm_dep)

find_package(OpenCV REQUIRED COMPONENTS core imgproc video dnn features2d imgcodecs)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
if(BUILD_TESTING)
  pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
endif()

add_subdirectory(lcmtypes)
add_subdirectory(common)
add_subdirectory(mapper)
add_subdirectory(offline)
add_subdirectory(localizer)
add_subdirectory(eval)
add_subdirectory(synth)
add_subdirectory(import)
add_subdirectory(tools)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()

configure_file(mmm.pc.in ${CMAKE_BINARY_DIR}/mmm.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/mmm.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
