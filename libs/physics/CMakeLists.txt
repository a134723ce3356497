# The source tree's root (also when a project of its own, tests/fuzz, adds this folder).
get_filename_component(AFM_PHYSICS_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
file(GLOB AFM_PHYSICS_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_physics STATIC ${AFM_PHYSICS_SRC})
target_include_directories(afm_physics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_physics PUBLIC afm_signal afm_core Eigen3::Eigen
                      SUNDIALS::cvode SUNDIALS::nvecserial)
target_compile_definitions(afm_physics PRIVATE AFM_PROFILE_DIR="${AFM_PHYSICS_ROOT}/profiles")

# Built-in instrument profiles are compiled into the library so an installed `afm` needs no
# source tree: profiles/*.json -> a generated table of (name, JSON text).
file(GLOB AFM_PROFILE_FILES CONFIGURE_DEPENDS ${AFM_PHYSICS_ROOT}/profiles/*.json)
# An edited profile re-runs the configure step (the table is generated there), not only a new one.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${AFM_PROFILE_FILES})
set(AFM_PROFILES_CPP ${CMAKE_CURRENT_BINARY_DIR}/profiles_embedded.cpp)
set(_body "// Generated from profiles/*.json by CMake. Do not edit.\n#include <map>\n#include <string>\nnamespace afm::physics {\nconst std::map<std::string, std::string>& EmbeddedProfiles() {\n  static const std::map<std::string, std::string> m = {\n")
foreach(f ${AFM_PROFILE_FILES})
  get_filename_component(n ${f} NAME_WE)
  file(READ ${f} txt)
  string(APPEND _body "    {\"${n}\", R\"afmjson(${txt})afmjson\"},\n")
endforeach()
string(APPEND _body "  };\n  return m;\n}\n}  // namespace afm::physics\n")
file(GENERATE OUTPUT ${AFM_PROFILES_CPP} CONTENT "${_body}")
target_sources(afm_physics PRIVATE ${AFM_PROFILES_CPP})
