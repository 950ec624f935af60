# import/: image folder / NCLT session / video file -> LCM log (DESIGN §7), and the program
# mmm-import.
add_library(mmm_import STATIC mmm_import.c mmm_import_video.c)
target_include_directories(mmm_import PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_import PUBLIC mmm_core mmm_msg mmm::lcm PRIVATE mmm_shim_cv mmm_shim_av m)
mmm_warnings(mmm_import)

add_executable(mmm-import mmm-import.c)
target_link_libraries(mmm-import PRIVATE mmm_import mmm_shim_av)
target_compile_definitions(mmm-import PRIVATE MMM_VERSION="${PROJECT_VERSION}")
mmm_warnings(mmm-import)
install(TARGETS mmm-import RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
