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

# Java classes for lcm-spy (tools/mmm-spy), generated with lcm-gen -j and packed into
# build/share/java/mmm_msg.jar when a JDK and LCM's lcm.jar (Debian: liblcm-java) are found;
# otherwise skipped with a message (nothing else needs them).
find_package(Java 1.8 COMPONENTS Development)
find_file(LCM_JAR lcm.jar PATHS /usr/share/java /usr/local/share/java NO_DEFAULT_PATH)
if(Java_JAVAC_EXECUTABLE AND Java_JAR_EXECUTABLE AND LCM_JAR)
  set(java_src ${CMAKE_CURRENT_BINARY_DIR}/java)
  set(java_cls ${CMAKE_CURRENT_BINARY_DIR}/java_classes)
  set(MMM_MSG_JAR ${CMAKE_BINARY_DIR}/share/java/mmm_msg.jar)
  set(gen_java "")
  foreach(f ${MMM_LCM_FILES})
    get_filename_component(n ${f} NAME_WE)
    list(APPEND gen_java ${java_src}/mmm_msg/${n}.java)
  endforeach()
  add_custom_command(
    OUTPUT ${MMM_MSG_JAR}
    COMMAND ${CMAKE_COMMAND} -E remove_directory ${java_src}
    COMMAND ${CMAKE_COMMAND} -E remove_directory ${java_cls}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${java_src} ${java_cls} ${CMAKE_BINARY_DIR}/share/java
    COMMAND ${LCM_GEN} -j --jpath ${java_src} ${MMM_LCM_FILES}
    COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -encoding UTF-8 --release 8 -cp ${LCM_JAR}
            -d ${java_cls} ${gen_java}
    COMMAND ${Java_JAR_EXECUTABLE} cf ${MMM_MSG_JAR} -C ${java_cls} mmm_msg
    DEPENDS ${MMM_LCM_FILES}
    COMMENT "lcm-gen -j + javac: ${MMM_MSG_JAR}"
    VERBATIM)
  add_custom_target(mmm_msg_java ALL DEPENDS ${MMM_MSG_JAR})
  set(MMM_MSG_JAR ${MMM_MSG_JAR} PARENT_SCOPE)
  set(LCM_JAR ${LCM_JAR} PARENT_SCOPE)
  message(STATUS "mmm: Java classes for lcm-spy: ${MMM_MSG_JAR}")
else()
  message(STATUS "mmm: no JDK (javac, jar) or no LCM lcm.jar (Debian: openjdk-17-jdk-headless, "
                 "liblcm-java): the Java classes for lcm-spy (tools/mmm-spy) are not built")
endif()
