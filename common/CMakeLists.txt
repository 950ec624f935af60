# mmm_core: libc-only building blocks shared by every module (no heap use).
add_library(mmm_core STATIC
  mmm_status.c mmm_arena.c mmm_log.c mmm_img.c mmm_rng.c mmm_camview.c mmm_crc32.c)
target_include_directories(mmm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_core PUBLIC mmm_msg m)
mmm_warnings(mmm_core)

# mmm_mapfile: the segment map codec (allocates at load time; not part of mmm_core).
add_library(mmm_mapfile STATIC mmm_map.c)
target_include_directories(mmm_mapfile PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_mapfile PUBLIC mmm_core mmm_msg)
mmm_warnings(mmm_mapfile)

# The C++ shims: plain C headers, backend linked PRIVATE. mmm_shim_cv holds one
# mmm_cv_<concern>.{h,cpp} pair per OpenCV concern (mmm_cv_internal.hpp is private).
add_library(mmm_shim_cv STATIC
  shim/mmm_cv_img.cpp shim/mmm_cv_orb.cpp shim/mmm_cv_klt.cpp shim/mmm_cv_dnn.cpp
  shim/mmm_cv_draw.cpp)
target_include_directories(mmm_shim_cv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/shim)
target_link_libraries(mmm_shim_cv PUBLIC mmm_core PRIVATE ${OpenCV_LIBS})
target_include_directories(mmm_shim_cv PRIVATE ${OpenCV_INCLUDE_DIRS})
mmm_warnings(mmm_shim_cv)

# mmm_shim_render: OpenCV rendering for the synthetic world (synth/ and its tests only).
add_library(mmm_shim_render STATIC shim/mmm_cv_render.cpp)
target_include_directories(mmm_shim_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/shim)
target_link_libraries(mmm_shim_render PUBLIC mmm_core PRIVATE ${OpenCV_LIBS})
target_include_directories(mmm_shim_render PRIVATE ${OpenCV_INCLUDE_DIRS})
mmm_warnings(mmm_shim_render)

add_library(mmm_shim_eig STATIC shim/mmm_eig.cpp)
target_include_directories(mmm_shim_eig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/shim)
target_link_libraries(mmm_shim_eig PUBLIC mmm_core PRIVATE Eigen3::Eigen)
mmm_warnings(mmm_shim_eig)

install(FILES mmm_status.h mmm_arena.h mmm_log.h mmm_img.h mmm_rng.h mmm_camview.h mmm_crc32.h mmm_map.h
              shim/mmm_cv_img.h shim/mmm_cv_orb.h shim/mmm_cv_klt.h shim/mmm_cv_dnn.h
              shim/mmm_cv_draw.h shim/mmm_cv_render.h shim/mmm_eig.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mmm)
install(TARGETS mmm_core ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})

# mmm_shim_av: the FFmpeg shim (video files for mmm-import video, and test videos); a C file,
# FFmpeg linked PRIVATE, no FFmpeg type in mmm_av.h.
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libswscale libavutil)
add_library(mmm_shim_av STATIC shim/mmm_av.c)
target_include_directories(mmm_shim_av PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/shim)
target_link_libraries(mmm_shim_av PUBLIC mmm_core PRIVATE PkgConfig::LIBAV m)
mmm_warnings(mmm_shim_av)
install(FILES shim/mmm_av.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mmm)
