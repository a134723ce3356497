# The web view of the instrument (issue 15) as a library without transport: HTTP request routing
# and the JSON API, users, sessions, Origin/CSRF checks, server-sent event encoding and the
# assembly of ImageLines into images. No iceoryx, Fast DDS or HTTP server header: the HTTP server
# (cpp-httplib) and the DDS client are the adapter's (cli/cmd_web.cpp). The page's files under
# assets/ are compiled in (generated web_assets.cpp): the binary serves every byte the page loads.
find_package(OpenSSL REQUIRED)  # PBKDF2 password hashes, random session tokens
file(GLOB AFM_WEB_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
file(GLOB AFM_WEB_ASSETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/assets/*)
set(AFM_WEB_ASSETS_CPP ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_custom_command(OUTPUT ${AFM_WEB_ASSETS_CPP}
                   COMMAND ${CMAKE_COMMAND} -DOUT=${AFM_WEB_ASSETS_CPP} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/assets
                           -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
                   DEPENDS ${AFM_WEB_ASSETS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
                   COMMENT "Embedding the web view's assets")
add_library(afm_web STATIC ${AFM_WEB_SRC} ${AFM_WEB_ASSETS_CPP})
target_include_directories(afm_web PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_web PUBLIC afm_core PRIVATE OpenSSL::Crypto)
