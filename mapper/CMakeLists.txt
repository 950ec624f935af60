# mapper/: the online mapper library (fixed memory; no malloc/free: tools/check_nm.sh, test
# test_online_link) and its program mmm-mapper.
add_library(mmm_mapper STATIC
  mmm_intake.c mmm_klt.c mmm_box.c mmm_edges.c mmm_pub.c mmm_mapper.c)
target_include_directories(mmm_mapper PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_mapper PUBLIC mmm_core mmm_shim_cv mmm_msg Threads::Threads m)
mmm_warnings(mmm_mapper)

add_executable(mmm-mapper mmm-mapper.c)
target_link_libraries(mmm-mapper PRIVATE mmm_mapper mmm::lcm)
mmm_warnings(mmm-mapper)
install(TARGETS mmm-mapper RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
