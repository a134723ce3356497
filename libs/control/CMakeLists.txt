# Controllers see measurements only: control depends on signal and core, never on physics.
file(GLOB AFM_CONTROL_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_control STATIC ${AFM_CONTROL_SRC})
target_include_directories(afm_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_control PUBLIC afm_signal afm_core)
