# The job system of the instrument as a library (no processes, no transport): queue, store,
# retry policy, the attempt of a job on a plant that streams RecordBlocks, wire names.
file(GLOB AFM_JOBS_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_jobs STATIC ${AFM_JOBS_SRC})
target_include_directories(afm_jobs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_jobs PUBLIC afm_scan afm_core)
