# One executable, one file per subcommand; each file registers itself with AFM_COMMAND.
file(GLOB AFM_CLI_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(afm ${AFM_CLI_SRC})
target_link_libraries(afm PRIVATE afm_transport afm_security afm_jobs afm_tune afm_scan afm_loop afm_recording afm_doctor afm_control afm_physics afm_signal afm_core)
