file(GLOB AFM_CORE_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_core STATIC ${AFM_CORE_SRC})
target_include_directories(afm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_core PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen)
