file(GLOB AFM_SCAN_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_scan STATIC ${AFM_SCAN_SRC})
target_include_directories(afm_scan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_scan PUBLIC afm_loop afm_tune afm_control afm_recording afm_physics afm_signal afm_core PRIVATE Freetype::Freetype ZLIB::ZLIB HDF5::HDF5)
