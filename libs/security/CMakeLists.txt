# Who may talk to the instrument (issue 12), as a library without transport: the security policy
# (afm-security-policy/1), the DDS topics each role and service may publish and subscribe, and the
# DDS Security documents (governance, permissions) and subject names made from them. Certificates
# and signatures are made by the CLI with openssl (`afm security`).
file(GLOB AFM_SECURITY_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_security STATIC ${AFM_SECURITY_SRC})
target_include_directories(afm_security PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_security PUBLIC afm_core)
