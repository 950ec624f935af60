# tools/vpc_cnn.cmake: the CNN place classifiers' tool side (issue 8): mmm_cnntool (network,
# map image descriptors + cache, class prototypes), mmm-cnnproto, mmm-cnnbench.
# (Named to sort after localize.cmake: it links mmm_cnntool into mmm-eval / mmm-localize.)
add_library(mmm_cnntool STATIC ${CMAKE_CURRENT_LIST_DIR}/mmm_cnntool.c)
target_include_directories(mmm_cnntool PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_cnntool PUBLIC mmm_loctool mmm_localizer mmm_mapfile mmm_shim_cv
                      mmm_core mmm::lcm m)
mmm_warnings(mmm_cnntool)

foreach(prog mmm-cnnproto mmm-cnnbench)
  add_executable(${prog} ${CMAKE_CURRENT_LIST_DIR}/${prog}.c)
  target_link_libraries(${prog} PRIVATE mmm_cnntool mmm_loctool mmm_localizer mmm_mapfile
                        mmm_shim_cv mmm_core mmm_msg mmm::lcm m)
  mmm_warnings(${prog})
endforeach()

if(TARGET mmm-eval)
  target_link_libraries(mmm-eval PRIVATE mmm_cnntool)
endif()
if(TARGET mmm-localize)
  target_link_libraries(mmm-localize PRIVATE mmm_cnntool)
endif()
