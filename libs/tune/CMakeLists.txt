# The instrument's tuning procedures (issue 13, thesis 5.2.3, 6.5, 6.9.1) as a library without
# transport: analysers of measured data (force curves, FRFs) and the selections made from them
# (set-point, I gain, scan-speed range). Nothing here reads a simulator's parameters: the inputs
# are what an experiment measured.
file(GLOB AFM_TUNE_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_tune STATIC ${AFM_TUNE_SRC})
target_include_directories(afm_tune PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_tune PUBLIC afm_control afm_signal afm_core)
