# Minimum-cost multicut solver (GAEC + KLj) and the `mmm-segment --graph` path.
add_library(mmm_solver STATIC
  ${CMAKE_CURRENT_LIST_DIR}/mmm_mc.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_mc_solve.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_gaec.c
  ${CMAKE_CURRENT_LIST_DIR}/mmm_kl.c)
target_include_directories(mmm_solver PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_solver PUBLIC mmm_core Threads::Threads m)
mmm_warnings(mmm_solver)

# The --graph command-line path of mmm-segment, as a library function.
add_library(mmm_graphcli STATIC ${CMAKE_CURRENT_LIST_DIR}/mmm_graphcli.c)
target_include_directories(mmm_graphcli PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_graphcli PUBLIC mmm_solver)
target_compile_definitions(mmm_graphcli PRIVATE MMM_VERSION_STRING="${PROJECT_VERSION}")
mmm_warnings(mmm_graphcli)

install(FILES ${CMAKE_CURRENT_LIST_DIR}/mmm_mc.h ${CMAKE_CURRENT_LIST_DIR}/mmm_gaec.h
              ${CMAKE_CURRENT_LIST_DIR}/mmm_kl.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mmm)
install(TARGETS mmm_solver ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
