# A lab's own controller, built ONLY against the public contract: include/afm/frames.hpp (the
# shared-memory payloads) and idl/afm.idl (its fastddsgen types, target afm_idl), plus iceoryx,
# Fast DDS and nlohmann_json. It links none of the project's libraries.
add_executable(afm-external-controller main.cpp)
target_include_directories(afm-external-controller PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(afm-external-controller PRIVATE afm_idl fastrtps fastcdr
                      iceoryx_posh::iceoryx_posh iceoryx_hoofs::iceoryx_hoofs nlohmann_json::nlohmann_json)
