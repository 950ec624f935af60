# localizer: the on-robot localizer (no heap in this library: `nm -u libmmm_localizer.a` lists
# no malloc/calloc/realloc/free) and the vocabulary file codec for the BOW baseline (allocates at
# build/load time only).
add_library(mmm_localizer STATIC
  mmm_mcl.c mmm_vpc.c mmm_vpc_mmmbow.c mmm_vpc_index.c mmm_vpc_bow.c mmm_vocab_lookup.c
  mmm_localizer.c mmm_vpc_cnn.c mmm_vpc_mmmcnn.c)
target_include_directories(mmm_localizer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_localizer PUBLIC mmm_core mmm_mapfile mmm_shim_cv mmm_msg m)
include(CheckCCompilerFlag)
check_c_compiler_flag(-mpopcnt MMM_HAVE_MPOPCNT)
if(MMM_HAVE_MPOPCNT AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  # hardware popcount for Hamming distances (x86-64 CPUs since 2008)
  target_compile_options(mmm_localizer PRIVATE -mpopcnt)
endif()
mmm_warnings(mmm_localizer)

add_library(mmm_vocabfile STATIC mmm_vocab.c)
target_include_directories(mmm_vocabfile PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_vocabfile PUBLIC mmm_localizer mmm_core mmm_mapfile)
if(MMM_HAVE_MPOPCNT AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  target_compile_options(mmm_vocabfile PRIVATE -mpopcnt)
endif()
mmm_warnings(mmm_vocabfile)

install(FILES mmm_mcl.h mmm_vpc.h mmm_vocab.h mmm_localizer.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mmm)
