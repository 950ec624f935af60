# tools/localize.cmake: mmm-localize, mmm-eval, mmm-vocab and their helper libraries.
add_library(mmm_evallib STATIC ${CMAKE_CURRENT_LIST_DIR}/mmm_eval.c)
target_include_directories(mmm_evallib PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_evallib PUBLIC mmm_localizer mmm_core)
mmm_warnings(mmm_evallib)

add_library(mmm_loctool STATIC ${CMAKE_CURRENT_LIST_DIR}/mmm_loctool.c ${CMAKE_CURRENT_LIST_DIR}/mmm_plot.c)
target_include_directories(mmm_loctool PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_loctool PUBLIC mmm_localizer mmm_vocabfile mmm_mapfile mmm_shim_cv mmm::lcm)
mmm_warnings(mmm_loctool)

foreach(prog mmm-localize mmm-eval mmm-vocab)
  add_executable(${prog} ${CMAKE_CURRENT_LIST_DIR}/${prog}.c)
  target_link_libraries(${prog} PRIVATE mmm_loctool mmm_evallib mmm_localizer mmm_vocabfile
                        mmm_mapfile mmm_shim_cv mmm_core mmm_msg mmm::lcm)
  mmm_warnings(${prog})
endforeach()
