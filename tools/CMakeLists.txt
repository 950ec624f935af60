# tools/: scripts, plus the benchmark programs they drive (they print figures only).

# tools/bench_mapper.sh: tracker against a bare KLT reference, alternating.
add_executable(mmm-bench-mapper mmm-bench-mapper.c)
target_link_libraries(mmm-bench-mapper PRIVATE mmm_mapper mmm::lcm)
mmm_warnings(mmm-bench-mapper)

# tools/bench_multicut.sh: a labelling scored against the instance's .vtx ground truth.
add_executable(mmm-mcscore mmm-mcscore.c)
target_link_libraries(mmm-mcscore PRIVATE m)
mmm_warnings(mmm-mcscore)

# CNN classifiers' per-query cost.
add_executable(mmm-cnnbench mmm-cnnbench.c)
target_link_libraries(mmm-cnnbench PRIVATE mmm_loctool mmm_localizer mmm_mapfile mmm_shim_cv
                      mmm_core mmm_msg mmm::lcm m)
mmm_warnings(mmm-cnnbench)

# mmm-bow/index class-descriptor matching, exact vs match_index 1, on maps built in memory.
add_executable(mmm-bench-vpc mmm-bench-vpc.c)
target_link_libraries(mmm-bench-vpc PRIVATE mmm_localizer mmm_mapfile mmm_core)
mmm_warnings(mmm-bench-vpc)

# MMM-OCD's per-query cost against the base tiny YOLO detection, alternating (issue 19).
add_executable(mmm-bench-mcl mmm-bench-mcl.c)
target_link_libraries(mmm-bench-mcl PRIVATE mmm_localizer mmm_core)
mmm_warnings(mmm-bench-mcl)

add_executable(mmm-bench-ocd mmm-bench-ocd.c)
target_link_libraries(mmm-bench-ocd PRIVATE mmm_loctool mmm_localizer mmm_mapfile mmm_shim_cv
                      mmm_core m)
mmm_warnings(mmm-bench-ocd)

# MMM-CNN's class recognition under descriptor transforms, per query traversal (issue 14).
add_executable(mmm-cnnstat mmm-cnnstat.c)
target_link_libraries(mmm-cnnstat PRIVATE mmm_loctool mmm_localizer mmm_mapfile mmm_shim_cv
                      mmm_core mmm_msg mmm::lcm m)
mmm_warnings(mmm-cnnstat)
