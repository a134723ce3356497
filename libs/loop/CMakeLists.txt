file(GLOB AFM_LOOP_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_loop STATIC ${AFM_LOOP_SRC})
target_include_directories(afm_loop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/../../include)
target_link_libraries(afm_loop PUBLIC afm_control afm_physics afm_signal afm_core)
