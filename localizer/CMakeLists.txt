# localizer/: the on-robot localizer library (no heap in it: `nm -u libmmm_localizer.a` lists
# no malloc/calloc/realloc/free), the vocabulary file codec for the BOW baseline (allocates at
# build/load time only), the program's workstation-side helpers (config file, log scanning,
# CNN classifier set-up; they allocate) and the program mmm-localize.
add_library(mmm_localizer STATIC
  mmm_mcl.c mmm_vpc.c mmm_vpc_mmmbow.c mmm_vpc_index.c mmm_vpc_bow.c mmm_vocab_lookup.c
  mmm_localizer.c mmm_vpc_cnn.c mmm_vpc_mmmcnn.c
  mmm_vpc_ocd.c)
target_include_directories(mmm_localizer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_localizer PUBLIC mmm_core mmm_mapfile mmm_shim_cv mmm_msg m)
include(CheckCCompilerFlag)
check_c_compiler_flag(-mpopcnt MMM_HAVE_MPOPCNT)
set(MMM_POPCNT OFF)
if(MMM_HAVE_MPOPCNT AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(MMM_POPCNT ON) # hardware popcount for Hamming distances (x86-64 CPUs since 2008)
endif()
if(MMM_POPCNT)
  target_compile_options(mmm_localizer PRIVATE -mpopcnt)
endif()
mmm_warnings(mmm_localizer)

add_library(mmm_vocabfile STATIC mmm_vocab.c)
target_include_directories(mmm_vocabfile PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_vocabfile PUBLIC mmm_localizer mmm_core mmm_mapfile)
if(MMM_POPCNT)
  target_compile_options(mmm_vocabfile PRIVATE -mpopcnt)
endif()
mmm_warnings(mmm_vocabfile)

# Workstation side of the localizer program (shared with eval/): mmm_lt_* (config file, log
# scanning, frame decoding, map costs, vocabulary build) and mmm_ct_* (the CNN classifiers'
# network, map image descriptors, class prototypes).
add_library(mmm_loctool STATIC mmm_loctool.c mmm_cnntool.c
  mmm_ocdtool.c)
target_include_directories(mmm_loctool PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mmm_loctool PUBLIC mmm_localizer mmm_vocabfile mmm_mapfile mmm_shim_cv
                      mmm_core mmm_msg mmm::lcm m)
mmm_warnings(mmm_loctool)

add_executable(mmm-localize mmm-localize.c)
target_link_libraries(mmm-localize PRIVATE mmm_loctool mmm_localizer mmm_vocabfile mmm_mapfile
                      mmm_shim_cv mmm_core mmm_msg mmm::lcm)
mmm_warnings(mmm-localize)
install(TARGETS mmm-localize RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(FILES mmm_mcl.h mmm_vpc.h mmm_vocab.h mmm_localizer.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mmm)
