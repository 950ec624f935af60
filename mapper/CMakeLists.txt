# mapper: the online mapper library (fixed memory; no malloc/free: tools/check_nm.sh) and
# its parts. The executable mmm-mapper lives in tools/mapper.cmake.
add_library(mmm_mapper STATIC
  mmm_intake.c mmm_klt.c mmm_box.c mmm_edges.c mmm_pub.c mmm_mapper.c)
target_include_directories(mmm_mapper PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_mapper PUBLIC mmm_core mmm_shim_cv mmm_msg m)
mmm_warnings(mmm_mapper)

# Each part of this folder keeps its targets in <part>.cmake, included here.
file(GLOB MMM_PARTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${MMM_PARTS})
  include(${part})
endforeach()
