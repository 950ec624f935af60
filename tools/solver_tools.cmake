# Multicut benchmark helpers: mmm-mcscore (labelling vs .vtx ground truth).
# The benchmark itself is tools/bench_multicut.sh (uses mmm-segment --graph and mmm-mcscore).
add_executable(mmm-mcscore ${CMAKE_CURRENT_LIST_DIR}/mmm-mcscore.c)
target_link_libraries(mmm-mcscore PRIVATE m)
mmm_warnings(mmm-mcscore)
