# One executable, one file per subcommand; each file registers itself with AFM_COMMAND.
file(GLOB AFM_CLI_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(afm ${AFM_CLI_SRC})
target_link_libraries(afm PRIVATE afm_transport afm_security afm_jobs afm_tune afm_scan afm_loop afm_recording afm_doctor afm_control afm_physics afm_signal afm_core)
# `afm web` (cmd_web.cpp): Debian's cpp-httplib 0.11 (a shared library built with OpenSSL, zlib
# and brotli: its pkg-config flags make the header declare what the library defines).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)  # GLOBAL: tests/system/web_view_test too
target_link_libraries(afm PRIVATE afm_web PkgConfig::CPPHTTPLIB)
