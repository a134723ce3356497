# The only code that includes iceoryx or Fast DDS headers: the shared-memory sample links and the
# DDS endpoints. The DDS types are generated from idl/afm.idl by fastddsgen at build time.
find_program(AFM_FASTDDSGEN fastddsgen REQUIRED)

set(afm_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(afm_gen_files ${afm_gen_dir}/afm.cxx ${afm_gen_dir}/afm.h
                  ${afm_gen_dir}/afmPubSubTypes.cxx ${afm_gen_dir}/afmPubSubTypes.h)
add_custom_command(
  OUTPUT ${afm_gen_files}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${afm_gen_dir}
  COMMAND ${AFM_FASTDDSGEN} -replace -d ${afm_gen_dir} ${PROJECT_SOURCE_DIR}/idl/afm.idl > ${afm_gen_dir}/fastddsgen.log
  DEPENDS ${PROJECT_SOURCE_DIR}/idl/afm.idl
  COMMENT "fastddsgen idl/afm.idl")
add_library(afm_idl STATIC ${afm_gen_dir}/afm.cxx ${afm_gen_dir}/afmPubSubTypes.cxx)
target_include_directories(afm_idl SYSTEM PUBLIC ${afm_gen_dir})
target_link_libraries(afm_idl PUBLIC fastcdr fastrtps)
target_compile_options(afm_idl PRIVATE -w)

file(GLOB afm_transport_src CONFIGURE_DEPENDS src/*.cpp)
add_library(afm_transport STATIC ${afm_transport_src})
target_include_directories(afm_transport PUBLIC include)
target_link_libraries(afm_transport PUBLIC afm_idl afm_loop afm_control afm_security afm_core
                      iceoryx_posh::iceoryx_posh iceoryx_hoofs::iceoryx_hoofs pthread)
