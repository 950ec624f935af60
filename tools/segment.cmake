# mmm-segment: dispatches --graph (offline/mmm_graphcli.c, target mmm_graphcli) and the
# --edges path (offline/mmm_segment_cli.c, expected in target mmm_offline). Until that file
# and target exist, tools/mmm-segment.c carries a weak stub for mmm_segment_edges_main.
if(NOT TARGET mmm-segment)
  add_executable(mmm-segment ${CMAKE_CURRENT_LIST_DIR}/mmm-segment.c)
  target_link_libraries(mmm-segment PRIVATE mmm_graphcli)
  if(TARGET mmm_offline AND EXISTS ${PROJECT_SOURCE_DIR}/offline/mmm_segment_cli.c)
    target_compile_definitions(mmm-segment PRIVATE MMM_HAVE_SEGMENT_CLI=1)
    target_link_libraries(mmm-segment PRIVATE mmm_offline)
  endif()
  mmm_warnings(mmm-segment)
  install(TARGETS mmm-segment RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
