# mmm_offline: the --edges path of mmm-segment (edge logs, bipartite graph, classes,
# baselines, map writer, reports, cross-season invariance). The solver is mmm_solver
# (offline/solver.cmake).
add_library(mmm_offline STATIC
  ${CMAKE_CURRENT_LIST_DIR}/mmm_edgelog.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_bgraph.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_segments.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_baselines.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_mapwrite.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_report.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_invariance.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_segment_cli.c)
target_include_directories(mmm_offline PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_offline PUBLIC
  mmm_solver mmm_mapfile mmm_shim_cv mmm_shim_eig mmm_core mmm_msg
  mmm::lcm Threads::Threads m)
target_compile_definitions(mmm_offline PRIVATE MMM_VERSION_STRING="${PROJECT_VERSION}")
mmm_warnings(mmm_offline)
