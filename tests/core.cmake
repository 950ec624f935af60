# Tests of common/ and lcmtypes/.
set(bc_dir ${CMAKE_CURRENT_BINARY_DIR}/bot_core_gen)
add_custom_command(
  OUTPUT ${bc_dir}/bot_core_image_t.c ${bc_dir}/bot_core_image_metadata_t.c
  COMMAND ${CMAKE_COMMAND} -E make_directory ${bc_dir}
  COMMAND ${LCM_GEN} --c --c-no-pubsub --c-cpath ${bc_dir} --c-hpath ${bc_dir}
          ${CMAKE_CURRENT_SOURCE_DIR}/data/bot_core_image_t.lcm
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/bot_core_image_t.lcm
  COMMENT "lcm-gen: bot_core.image_t reference definition"
  VERBATIM)
add_library(bot_core_ref STATIC ${bc_dir}/bot_core_image_t.c ${bc_dir}/bot_core_image_metadata_t.c)
target_include_directories(bot_core_ref PUBLIC ${bc_dir})
target_link_libraries(bot_core_ref PUBLIC mmm::lcm)
target_compile_options(bot_core_ref PRIVATE -w)

mmm_add_test(test_msg SOURCES test_msg.c LIBS mmm_core bot_core_ref LABELS unit)
mmm_add_test(test_core SOURCES test_core.c LIBS mmm_core LABELS unit)
mmm_add_test(test_cv SOURCES test_cv.c LIBS mmm_shim_cv mmm_shim_eig LABELS unit)
mmm_add_test(test_map SOURCES test_map.c LIBS mmm_mapfile LABELS unit)
