# eval/: the paper's evaluation protocol (Top-X with NMS over test runs), the Top-X plot, and
# the programs mmm-eval, mmm-vocab (BOW baseline vocabulary) and mmm-cnnproto (CNN class
# prototypes).
add_library(mmm_evallib STATIC mmm_eval.c mmm_plot.c)
target_include_directories(mmm_evallib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_evallib PUBLIC mmm_localizer mmm_core PRIVATE mmm_shim_cv m)
mmm_warnings(mmm_evallib)

foreach(prog mmm-eval mmm-vocab mmm-cnnproto mmm-diag)
  add_executable(${prog} ${prog}.c)
  target_link_libraries(${prog} PRIVATE mmm_evallib mmm_loctool mmm_localizer mmm_vocabfile
                        mmm_mapfile mmm_shim_cv mmm_core mmm_msg mmm::lcm m)
  mmm_warnings(${prog})
  install(TARGETS ${prog} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()

# MMM-OCD (issue 19): training of the fine-tuned tiny YOLOv3 and its program mmm-ocdtrain.
add_library(mmm_ocdtrain STATIC mmm_ocdtrain.c)
target_include_directories(mmm_ocdtrain PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_ocdtrain PUBLIC mmm_loctool mmm_localizer mmm_mapfile mmm_shim_cv
                      mmm_core m)
mmm_warnings(mmm_ocdtrain)
add_executable(mmm-ocdtrain mmm-ocdtrain.c)
target_link_libraries(mmm-ocdtrain PRIVATE mmm_ocdtrain mmm_loctool mmm_localizer mmm_mapfile
                      mmm_shim_cv mmm_core mmm_msg mmm::lcm m)
mmm_warnings(mmm-ocdtrain)
install(TARGETS mmm-ocdtrain RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
