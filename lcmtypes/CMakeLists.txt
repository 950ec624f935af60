# Generates C for the message types listed here (add a new .lcm file to the list) at build
# time, never committed, into the build tree.
set(MMM_LCM_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/box_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/boxes_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/edge_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/edges_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/frame_box_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/hypothesis_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/image_metadata_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/image_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/loc_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/map_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/pose_t.lcm
  ${CMAKE_CURRENT_SOURCE_DIR}/status_t.lcm
)
set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(gen_c "")
set(gen_h "")
foreach(f ${MMM_LCM_FILES})
  get_filename_component(n ${f} NAME_WE)
  list(APPEND gen_c ${gen_dir}/mmm_msg_${n}.c)
  list(APPEND gen_h ${gen_dir}/mmm_msg_${n}.h)
endforeach()
add_custom_command(
  OUTPUT ${gen_c} ${gen_h}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}
  COMMAND ${LCM_GEN} --c --c-no-pubsub --c-cpath ${gen_dir} --c-hpath ${gen_dir} ${MMM_LCM_FILES}
  DEPENDS ${MMM_LCM_FILES}
  COMMENT "lcm-gen: mmm_msg types"
  VERBATIM)
add_library(mmm_msg STATIC ${gen_c})
target_include_directories(mmm_msg PUBLIC ${gen_dir})
target_link_libraries(mmm_msg PUBLIC mmm::lcm)
target_compile_options(mmm_msg PRIVATE -w)
# lcm-gen's decoders (and lcm_coretypes.h, inlined here) call memcpy(NULL, src, 0) for a
# zero-length byte array (e.g. map_t.packed_classes of a map without entries: lcm_malloc(0)
# returns NULL). That is UB by the letter of C11 but harmless in glibc; the code is generated,
# not ours, so only this check is switched off, and only for these sources.
if(MMM_SANITIZE OR MMM_FUZZ)
  target_compile_options(mmm_msg PRIVATE -fno-sanitize=nonnull-attribute)
endif()
