# Each part of this folder keeps its targets in <part>.cmake, included here.
file(GLOB MMM_PARTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${MMM_PARTS})
  include(${part})
endforeach()
