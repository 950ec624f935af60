# Synthetic route world: library mmm_synth, programs mmm-synth and mmm-contact.
add_library(mmm_synth STATIC ${CMAKE_CURRENT_LIST_DIR}/mmm_synth.c)
target_include_directories(mmm_synth PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(mmm_synth PUBLIC mmm_core mmm_msg mmm_shim_cv mmm::lcm m)
mmm_warnings(mmm_synth)

add_executable(mmm-synth ${CMAKE_CURRENT_LIST_DIR}/mmm-synth.c)
target_link_libraries(mmm-synth PRIVATE mmm_synth)
mmm_warnings(mmm-synth)

add_executable(mmm-contact ${CMAKE_CURRENT_LIST_DIR}/mmm-contact.c)
target_link_libraries(mmm-contact PRIVATE mmm_core mmm_msg mmm_shim_cv mmm::lcm m)
mmm_warnings(mmm-contact)
