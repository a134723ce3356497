file(GLOB AFM_BENCH_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${AFM_BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE afm_scan afm_loop afm_doctor afm_control afm_physics afm_signal afm_core benchmark::benchmark)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  target_compile_definitions(${name} PRIVATE AFM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
# The networked instrument's benchmark plays afm-plant against the real services.
target_link_libraries(instrument_bench PRIVATE afm_transport)
target_compile_definitions(instrument_bench PRIVATE AFM_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
add_dependencies(instrument_bench afm-controller afm-scan)
# The status under load runs a whole instrument (`afm up`) and speaks DDS as its clients.
target_link_libraries(load_bench PRIVATE afm_transport afm_jobs)
target_compile_definitions(load_bench PRIVATE AFM_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
add_dependencies(load_bench afm afm-plant afm-controller afm-scan afm-tuner)
# The sweep benchmark runs `afm sweep` and `afm sim` (issue 15).
target_compile_definitions(sweep_bench PRIVATE AFM_BIN_DIR="${CMAKE_BINARY_DIR}/bin" AFM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(sweep_bench afm)
