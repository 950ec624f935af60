# synth/: the synthetic route world (any length, several seasons, exact ground truth) and the
# programs mmm-synth and mmm-contact.
add_library(mmm_synth STATIC mmm_synth.c)
target_include_directories(mmm_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_synth PUBLIC mmm_core mmm_msg mmm_shim_cv mmm_shim_render mmm::lcm m)
mmm_warnings(mmm_synth)

add_executable(mmm-synth mmm-synth.c)
target_link_libraries(mmm-synth PRIVATE mmm_synth)
mmm_warnings(mmm-synth)

add_executable(mmm-contact mmm-contact.c)
target_link_libraries(mmm-contact PRIVATE mmm_core mmm_msg mmm_shim_cv mmm_shim_render mmm::lcm m)
mmm_warnings(mmm-contact)
install(TARGETS mmm-synth mmm-contact RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
