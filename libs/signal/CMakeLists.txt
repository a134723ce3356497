file(GLOB AFM_SIGNAL_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_signal STATIC ${AFM_SIGNAL_SRC})
target_include_directories(afm_signal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_signal PUBLIC afm_core Eigen3::Eigen)
