# Test harness: one cmocka executable and one add_test per tests/test_<module>.c.
# The areas follow in the order of the folders they test.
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

# ---- core --------------------------------------------------------------------
# Tests of common/ and lcmtypes/.
set(bc_dir ${CMAKE_CURRENT_BINARY_DIR}/bot_core_gen)
add_custom_command(
  OUTPUT ${bc_dir}/bot_core_image_t.c ${bc_dir}/bot_core_image_metadata_t.c
  COMMAND ${CMAKE_COMMAND} -E make_directory ${bc_dir}
  COMMAND ${LCM_GEN} --c --c-no-pubsub --c-cpath ${bc_dir} --c-hpath ${bc_dir}
          ${CMAKE_CURRENT_SOURCE_DIR}/data/bot_core_image_t.lcm
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/bot_core_image_t.lcm
  COMMENT "lcm-gen: bot_core.image_t reference definition"
  VERBATIM)
add_library(bot_core_ref STATIC ${bc_dir}/bot_core_image_t.c ${bc_dir}/bot_core_image_metadata_t.c)
target_include_directories(bot_core_ref PUBLIC ${bc_dir})
target_link_libraries(bot_core_ref PUBLIC mmm::lcm)
target_compile_options(bot_core_ref PRIVATE -w)

mmm_add_test(test_msg SOURCES test_msg.c LIBS mmm_core bot_core_ref LABELS unit)
mmm_add_test(test_core SOURCES test_core.c LIBS mmm_core LABELS unit)
mmm_add_test(test_cv SOURCES test_cv.c LIBS mmm_shim_cv mmm_shim_eig LABELS unit)
mmm_add_test(test_map SOURCES test_map.c LIBS mmm_mapfile LABELS unit)

# ---- mapper ------------------------------------------------------------------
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
mmm_add_test(test_mapper_threads SOURCES test_mapper_threads.c LIBS mmm_mapper mmm::lcm
             LABELS unit TIMEOUT 600)
add_dependencies(test_mapper_threads mmm-mapper)
mmm_add_test(test_mapper_replay SOURCES test_mapper_replay.c LIBS mmm_mapper mmm::lcm
             LABELS replay TIMEOUT 900)
add_dependencies(test_mapper_replay mmm-mapper)

# CI check: the fixed-memory libraries never call the heap (STYLE 3).
add_test(NAME test_mapper_nm_no_heap
         COMMAND ${PROJECT_SOURCE_DIR}/tools/check_nm.sh
                 $<TARGET_FILE:mmm_mapper> $<TARGET_FILE:mmm_core>
                 $<TARGET_FILE:mmm_localizer>)
set_tests_properties(test_mapper_nm_no_heap PROPERTIES LABELS unit)

# STYLE 1: the online libraries link none of the offline, eval, synth or import code (their
# link lines as CMake resolves them, and every mmm_ symbol they use).
foreach(t mmm_mapper mmm_localizer)
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/link_${t}.txt
       CONTENT "$<TARGET_PROPERTY:${t},LINK_LIBRARIES>")
endforeach()
set(mmm_forbidden mmm_solver mmm_offline mmm_evallib mmm_loctool mmm_synth mmm_shim_render
    mmm_import mmm_vocabfile mmm_ocdtrain)
set(mmm_forbidden_files "")
foreach(t ${mmm_forbidden})
  list(APPEND mmm_forbidden_files $<TARGET_FILE:${t}>)
endforeach()
add_test(NAME test_online_link
         COMMAND ${PROJECT_SOURCE_DIR}/tools/check_online_link.sh
                 --online "$<TARGET_FILE:mmm_mapper>,$<TARGET_FILE:mmm_localizer>"
                 --allowed "$<TARGET_FILE:mmm_core>,$<TARGET_FILE:mmm_mapfile>,$<TARGET_FILE:mmm_shim_cv>,$<TARGET_FILE:mmm_msg>"
                 --forbidden "$<JOIN:${mmm_forbidden_files},,>"
                 --link-line ${CMAKE_CURRENT_BINARY_DIR}/link_mmm_mapper.txt
                 --link-line ${CMAKE_CURRENT_BINARY_DIR}/link_mmm_localizer.txt)
set_tests_properties(test_online_link PROPERTIES LABELS unit)
# ... and the check does fail: mmm_offline uses the Eigen shim, which is forbidden here.
add_test(NAME test_online_link_detects_offline_use
         COMMAND ${PROJECT_SOURCE_DIR}/tools/check_online_link.sh
                 --online "$<TARGET_FILE:mmm_offline>"
                 --allowed "$<TARGET_FILE:mmm_core>,$<TARGET_FILE:mmm_mapfile>,$<TARGET_FILE:mmm_shim_cv>,$<TARGET_FILE:mmm_msg>"
                 --forbidden "$<TARGET_FILE:mmm_shim_eig>")
set_tests_properties(test_online_link_detects_offline_use PROPERTIES LABELS unit
                     PASS_REGULAR_EXPRESSION "FAIL: libmmm_offline.a uses symbols of forbidden libraries: mmm_")

# ---- solver ------------------------------------------------------------------
# Tests of the multicut solver (offline/mmm_mc, mmm_gaec, mmm_kl).
mmm_add_test(test_mc SOURCES test_mc.c LIBS mmm_solver LABELS unit TIMEOUT 300)
mmm_add_test(test_gaec SOURCES test_gaec.c LIBS mmm_solver LABELS unit)
mmm_add_test(test_kl SOURCES test_kl.c LIBS mmm_solver LABELS unit)
mmm_add_test(test_graphcli SOURCES test_graphcli.c LIBS mmm_segment_prog LABELS unit)

# ---- segment -----------------------------------------------------------------
# Tests of the --edges path of mmm-segment (target mmm_offline).
mmm_add_test(test_edgelog SOURCES test_edgelog.c LIBS mmm_offline LABELS unit)
mmm_add_test(test_bgraph SOURCES test_bgraph.c LIBS mmm_offline LABELS unit)
mmm_add_test(test_segments SOURCES test_segments.c LIBS mmm_offline LABELS unit)
mmm_add_test(test_mapwrite SOURCES test_mapwrite.c LIBS mmm_offline LABELS unit TIMEOUT 600)
add_dependencies(test_mapwrite mmm-segment)

# ---- localize ----------------------------------------------------------------
# Tests of localizer/ and the evaluation (eval/mmm_eval.h).
mmm_add_test(test_mcl SOURCES test_mcl.c LIBS mmm_localizer LABELS unit)
mmm_add_test(test_eval SOURCES test_eval.c LIBS mmm_evallib LABELS unit)
mmm_add_test(test_vpc SOURCES test_vpc.c LIBS mmm_localizer mmm_vocabfile mmm_shim_cv LABELS unit)
mmm_add_test(test_localizer SOURCES test_localizer.c LIBS mmm_localizer mmm_shim_cv mmm::lcm LABELS unit)
add_dependencies(test_localizer mmm-localize)

# ---- offline_loc -------------------------------------------------------------
# Corrupt offline files (map files, camera/query logs) given to the real mmm-localize and
# mmm-eval binaries (tests/test_offline_files_loc.c; map from tests/mmm_loc_fixture.h).
mmm_add_test(test_offline_files_loc SOURCES test_offline_files_loc.c
             LIBS mmm_core mmm_mapfile mmm_shim_cv mmm_msg mmm::lcm m LABELS unit TIMEOUT 120)
add_dependencies(test_offline_files_loc mmm-localize mmm-eval mmm-diag)

# ---- orbpre ------------------------------------------------------------------
# Tests of the ORB extractor with photometric preprocessing (common/shim orbpre block).
mmm_add_test(test_orbpre SOURCES test_orbpre.c LIBS mmm_loctool mmm_localizer mmm_shim_cv LABELS unit
             TIMEOUT 900)
add_dependencies(test_orbpre mmm-segment mmm-eval mmm-vocab mmm-localize)

# ---- cnn ---------------------------------------------------------------------
# Tests of the CNN descriptor (common/shim cnn block) and the cnn / mmm-cnn classifiers.
mmm_add_test(test_cnn SOURCES test_cnn.c LIBS mmm_loctool mmm_localizer mmm_mapfile mmm_shim_cv
             mmm_core mmm::lcm LABELS unit TIMEOUT 600)
# test_cnn runs mmm-cnnproto on a crafted map and log
add_dependencies(test_cnn mmm-cnnproto)

# ---- hostile -----------------------------------------------------------------
# Hostile streams played into the real mmm-mapper and mmm-localize binaries
# (tests/test_hostile.c; the localizer's map is built by tests/mmm_loc_fixture.h).
mmm_add_test(test_hostile SOURCES test_hostile.c
             LIBS mmm_core mmm_mapfile mmm_shim_cv mmm_msg mmm::lcm m LABELS unit TIMEOUT 300)
add_dependencies(test_hostile mmm-mapper mmm-localize)
# Corrupt offline files given to the real mmm-segment binary (tests/test_offline_files.c).
mmm_add_test(test_offline_files SOURCES test_offline_files.c LIBS mmm_msg mmm::lcm
             LABELS unit TIMEOUT 120)
add_dependencies(test_offline_files mmm-segment)
# Every program's failure paths from one table: exit code, a reason on every error line, the
# file named (tests/test_errors.c, issue 17).
mmm_add_test(test_errors SOURCES test_errors.c LIBS mmm_loctool mmm_localizer mmm_shim_cv mmm_msg mmm::lcm
             LABELS unit TIMEOUT 300)
add_dependencies(test_errors mmm-segment mmm-localize mmm-eval mmm-diag mmm-vocab mmm-cnnproto
                 mmm-mapper mmm-import mmm-synth mmm-contact)

# ---- import ------------------------------------------------------------------
# Importer tests: run the built mmm-import and read the logs back; replay over LCM udpm
# inside a private network namespace.
mmm_add_test(test_import SOURCES test_import.c LIBS mmm_import mmm_shim_cv mmm_core
             LABELS unit TIMEOUT 300)
add_dependencies(test_import mmm-import)
target_link_libraries(test_import PRIVATE mmm::lcm)

# The video importer and the FFmpeg shim, on small videos the test writes itself.
mmm_add_test(test_video SOURCES test_video.c LIBS mmm_import mmm_shim_av mmm_shim_cv mmm_core
             LABELS unit TIMEOUT 120)
add_dependencies(test_video mmm-import)
target_link_libraries(test_video PRIVATE mmm::lcm)
# Test helper: writes videos (fuzz seeds, real-footage clips) with the shim's writer.
add_executable(mmm_mkvideo mmm_mkvideo.c)
target_link_libraries(mmm_mkvideo PRIVATE mmm_shim_av mmm_shim_cv mmm_core)
mmm_warnings(mmm_mkvideo)

mmm_add_test(test_replay SOURCES test_replay.c LIBS mmm_shim_cv mmm_core
             LABELS replay TIMEOUT 300)
add_dependencies(test_replay mmm-import)
target_link_libraries(test_replay PRIVATE mmm::lcm)

# ---- synth -------------------------------------------------------------------
# Tests of the synthetic route world (synth/).
mmm_add_test(test_synth SOURCES test_synth.c LIBS mmm_synth mmm_shim_cv mmm_shim_render LABELS unit TIMEOUT 900)
add_dependencies(test_synth mmm-synth mmm-contact)

# ---- fuzz --------------------------------------------------------------------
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
  # Hardening fuzz targets (tools/fuzz.sh runs them): the mapper's CAMERA/POSE/BOXES intake,
  # the importers' CSV and NCLT track readers, the plain graph reader, the MMM_EDGES log reader,
  # the localizer's CAMERA/POSE intake.
  mmm_add_fuzz(mapper mmm_mapper)
  mmm_add_fuzz(csv mmm_import)
  target_include_directories(fuzz_csv PRIVATE ${PROJECT_SOURCE_DIR}/import)
  mmm_add_fuzz(nclt mmm_import m)
  target_include_directories(fuzz_nclt PRIVATE ${PROJECT_SOURCE_DIR}/import)
  mmm_add_fuzz(mcplain mmm_solver m)
  mmm_add_fuzz(edgelog mmm_offline)
  # the localizer's CAMERA/POSE intake as mmm-localize drives it, on the hand-made test map
  mmm_add_fuzz(localizer mmm_localizer mmm_mapfile mmm_shim_cv mmm_core m)
  target_include_directories(fuzz_localizer PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  # the video importer's reader: the FFmpeg shim's demuxer/decoder entry
  mmm_add_fuzz(video mmm_shim_av mmm_core)
  # memfd_create through syscall() (tests/fuzz/mmm_fuzz_file.h)
  foreach(t csv nclt mcplain edgelog video)
    target_compile_definitions(fuzz_${t} PRIVATE _GNU_SOURCE)
  endforeach()
  endif()

# ---- python ------------------------------------------------------------------
# python/ (the mmm package): pytest over python/tests, run by tests/test_python.sh with the
# first interpreter that has numpy, lcm and pytest (skipped, saying what is missing, without
# one). mmm-mapdump prints a map as the C reader sees it, for the reader comparison.
add_executable(mmm-mapdump mmm_mapdump.c)
target_link_libraries(mmm-mapdump PRIVATE mmm_mapfile mmm_core)
mmm_warnings(mmm-mapdump)
add_test(NAME test_python COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_python.sh)
set_tests_properties(test_python PROPERTIES LABELS unit TIMEOUT 300 SKIP_RETURN_CODE 77
  ENVIRONMENT "MMM_BIN_DIR=${CMAKE_BINARY_DIR}/bin;MMM_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_python")
# python/mmm_msg/ (committed) is what lcm-gen -p makes of lcmtypes/ now
add_test(NAME test_python_generated COMMAND ${PROJECT_SOURCE_DIR}/tools/gen_python.sh --check)
set_tests_properties(test_python_generated PROPERTIES LABELS unit ENVIRONMENT "LCM_GEN=${LCM_GEN}")

# ---- spy ---------------------------------------------------------------------
# tools/mmm-spy under Xvfb on a private-namespace udpm bus fed by the live mapper; the
# screenshot is kept as build/tests/tmp_spy/mmm_spy.png. MmmLogDecode decodes a recorded
# log with lcm-spy's own type lookup (tests/test_spy.sh).
if(MMM_MSG_JAR)
  set(spy_cls ${CMAKE_CURRENT_BINARY_DIR}/java)
  add_custom_command(
    OUTPUT ${spy_cls}/MmmLogDecode.class
    COMMAND ${CMAKE_COMMAND} -E make_directory ${spy_cls}
    COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -encoding UTF-8 -cp ${LCM_JAR} -d ${spy_cls}
            ${CMAKE_CURRENT_SOURCE_DIR}/MmmLogDecode.java
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/MmmLogDecode.java
    COMMENT "javac: MmmLogDecode (test helper)"
    VERBATIM)
  add_custom_target(mmm_spy_check ALL DEPENDS ${spy_cls}/MmmLogDecode.class)
endif()
add_test(NAME test_spy COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_spy.sh)
set_tests_properties(test_spy PROPERTIES LABELS replay TIMEOUT 300 SKIP_RETURN_CODE 77
  ENVIRONMENT "MMM_BIN_DIR=${CMAKE_BINARY_DIR}/bin;MMM_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp_spy;MMM_MSG_JAR=${MMM_MSG_JAR};LCM_JAR=${LCM_JAR};MMM_SPY_CLASSES=${CMAKE_CURRENT_BINARY_DIR}/java")

# ---- ocd ---------------------------------------------------------------------
# MMM-OCD (issue 19): tiny YOLOv3 heads trained on a synthetic route's classes, the darknet
# files in OpenCV DNN, the ocd classifier, clear errors on corrupt or foreign detector files.
mmm_add_test(test_ocd SOURCES test_ocd.c LIBS mmm_ocdtrain mmm_loctool mmm_localizer mmm_mapfile
             mmm_shim_cv mmm_core mmm::lcm m LABELS unit TIMEOUT 300)
add_dependencies(test_ocd mmm-ocdtrain mmm-eval mmm-localize)
