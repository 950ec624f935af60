# mmm-mapper (online mapper node) and its benchmark helper.
add_executable(mmm-mapper ${CMAKE_CURRENT_SOURCE_DIR}/mmm-mapper.c)
target_link_libraries(mmm-mapper PRIVATE mmm_mapper mmm::lcm)
mmm_warnings(mmm-mapper)
install(TARGETS mmm-mapper RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Benchmark helper of tools/bench_mapper.sh (prints figures only).
add_executable(mmm-bench-mapper ${CMAKE_CURRENT_SOURCE_DIR}/mmm-bench-mapper.c)
target_link_libraries(mmm-bench-mapper PRIVATE mmm_mapper mmm::lcm)
mmm_warnings(mmm-bench-mapper)
