# Clients of another DDS vendor, built ONLY against the public contract: idl/afm.idl (types made by
# Cyclone DDS's idlc), include/afm/frames.hpp (the shared-memory payloads) and docs/services.md.
# They link none of the project's libraries. Cyclone DDS: Debian's cyclonedds-dev + cyclonedds-tools.
find_package(CycloneDDS REQUIRED)
idlc_generate(TARGET afm_cyclone_types FILES ${PROJECT_SOURCE_DIR}/idl/afm.idl DEFAULT_EXTENSIBILITY final)
add_executable(afm-cyclone-client client.c)
target_link_libraries(afm-cyclone-client PRIVATE afm_cyclone_types CycloneDDS::ddsc)
add_executable(afm-cyclone-controller controller.cpp)
target_include_directories(afm-cyclone-controller PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/examples/external-controller)
target_link_libraries(afm-cyclone-controller PRIVATE afm_cyclone_types CycloneDDS::ddsc
                      iceoryx_posh::iceoryx_posh iceoryx_hoofs::iceoryx_hoofs nlohmann_json::nlohmann_json)
