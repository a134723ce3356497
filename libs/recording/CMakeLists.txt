# The recording format afm-recording/1 (JSON sidecar + CSV): read by the doctor and afm sim's
# replay, written by the plant, afm-scan and afm sim's recorder. Builds on physics (a nominal may
# name a profile), signal and core; never on the doctor.
file(GLOB AFM_RECORDING_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(afm_recording STATIC ${AFM_RECORDING_SRC})
target_include_directories(afm_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(afm_recording PUBLIC afm_physics afm_signal afm_core)
