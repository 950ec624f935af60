# offline/: the multicut solver, the --edges stages (edge logs, bipartite graph, classes,
# baselines, map writer, reports, cross-season invariance) and the program mmm-segment.

# Minimum-cost multicut solver (GAEC + KLj).
add_library(mmm_solver STATIC mmm_mc.c mmm_mc_solve.c mmm_gaec.c mmm_kl.c)
target_include_directories(mmm_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_solver PUBLIC mmm_core Threads::Threads m)
mmm_warnings(mmm_solver)

# The segmentation stages behind `mmm-segment --edges`.
add_library(mmm_offline STATIC
  mmm_edgelog.c mmm_bgraph.c mmm_segments.c mmm_baselines.c mmm_mapwrite.c mmm_report.c
  mmm_invariance.c)
target_include_directories(mmm_offline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_offline PUBLIC
  mmm_solver mmm_mapfile mmm_shim_cv mmm_shim_eig mmm_core mmm_msg
  mmm::lcm Threads::Threads m)
mmm_warnings(mmm_offline)

# mmm-segment: its argument parsing and printing (both paths) as an object library, so that
# test_graphcli runs the --graph path in process; main() is mmm-segment.c.
add_library(mmm_segment_prog OBJECT mmm-segment-graph.c mmm-segment-edges.c)
target_include_directories(mmm_segment_prog PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_segment_prog PUBLIC mmm_offline mmm_solver)
target_compile_definitions(mmm_segment_prog PRIVATE MMM_VERSION_STRING="${PROJECT_VERSION}")
mmm_warnings(mmm_segment_prog)

add_executable(mmm-segment mmm-segment.c)
target_link_libraries(mmm-segment PRIVATE mmm_segment_prog)
mmm_warnings(mmm-segment)
install(TARGETS mmm-segment RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(FILES mmm_mc.h mmm_gaec.h mmm_kl.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mmm)
install(TARGETS mmm_solver ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
