# The libFuzzer targets (issue 11): a project of its own, built from the few libraries the targets
# need, never a second full build of the instrument. tests/fuzz/run.sh configures it:
#   cmake -S tests/fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++-14
# Undefined behaviour aborts (-fno-sanitize-recover=all); the targets link -fsanitize=fuzzer.
cmake_minimum_required(VERSION 3.22)
project(afm_fuzz LANGUAGES CXX)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "tests/fuzz needs clang with libFuzzer (Debian: clang-14 libclang-rt-14-dev): "
                      "configure with -DCMAKE_CXX_COMPILER=clang++-14 (tests/fuzz/run.sh does)")
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
get_filename_component(AFM_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(SUNDIALS 6 REQUIRED)  # libs/physics links CVODE (its reference solver)

set(AFM_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=all)
add_compile_options(-fno-omit-frame-pointer -fsanitize=fuzzer-no-link ${AFM_SANITIZERS})
add_link_options(${AFM_SANITIZERS})

# What is compiled here, and how (build time: a fresh CI machine compiles all of it):
# - libs/core, libs/recording and the sources of libs/scan, libs/jobs and libs/doctor below (the
#   JSON walks, limits, admission and command decisions): ASan + UBSan + coverage, -O1 -g1.
# - libs/physics and libs/control, whose components parse their own parameters from profiles and
#   jobs: coverage only (the fuzzer is guided through their parsers), -O0 -g0; ASan does not
#   check them (it halves their Eigen-heavy compile time).
# - libs/signal and libs/loop (numerics, no parser): with -DAFM_NUMERICS_BUILD=<the instrument's
#   build folder> (run.sh passes it when that folder has them) the targets link that build's
#   static libraries (g++, same libstdc++ ABI, uninstrumented); otherwise compiled here like
#   physics.
set(AFM_FAST -O1 -g1)
set(AFM_COVERAGE_ONLY -O0 -g0 -fno-sanitize=address,undefined)
foreach(lib core recording physics control)
  add_subdirectory(${AFM_ROOT}/libs/${lib} libs/${lib})
endforeach()
target_compile_options(afm_core PRIVATE ${AFM_FAST})
target_compile_options(afm_recording PRIVATE ${AFM_FAST})
target_compile_options(afm_physics PRIVATE ${AFM_COVERAGE_ONLY})
target_compile_options(afm_control PRIVATE ${AFM_COVERAGE_ONLY})
set(AFM_NUMERICS_BUILD "" CACHE PATH "the instrument's build folder whose libs/<lib>/libafm_<lib>.a (signal, loop) the targets link")
if(AFM_NUMERICS_BUILD)
  set(_afm_deps_signal afm_core Eigen3::Eigen)
  set(_afm_deps_loop afm_control afm_physics afm_signal afm_core)
  foreach(lib signal loop)
    set(_a ${AFM_NUMERICS_BUILD}/libs/${lib}/libafm_${lib}.a)
    if(NOT EXISTS ${_a})
      message(FATAL_ERROR "AFM_NUMERICS_BUILD=${AFM_NUMERICS_BUILD} has no ${_a} (build the instrument first)")
    endif()
    add_library(afm_${lib} STATIC IMPORTED GLOBAL)
    set_target_properties(afm_${lib} PROPERTIES IMPORTED_LOCATION ${_a}
                          INTERFACE_INCLUDE_DIRECTORIES ${AFM_ROOT}/libs/${lib}/include
                          INTERFACE_LINK_LIBRARIES "${_afm_deps_${lib}}")
  endforeach()
  set_property(TARGET afm_loop APPEND PROPERTY INTERFACE_INCLUDE_DIRECTORIES ${AFM_ROOT}/include)
else()
  foreach(lib signal loop)
    add_subdirectory(${AFM_ROOT}/libs/${lib} libs/${lib})
    target_compile_options(afm_${lib} PRIVATE ${AFM_COVERAGE_ONLY})
  endforeach()
endif()

# libs/scan and libs/jobs: the link closure of the targets (job parsing, admission, the queue, the
# experiment and plant-run readers, the command decisions, the memory store).
set(AFM_SCAN_SRC job image_png_options trajectory sequence run_parts injection experiment_recording approach_run plant_runs controller_commands
    tune_request)
list(TRANSFORM AFM_SCAN_SRC PREPEND ${AFM_ROOT}/libs/scan/src/)
list(TRANSFORM AFM_SCAN_SRC APPEND .cpp)
add_library(afm_scan STATIC ${AFM_SCAN_SRC})
target_compile_options(afm_scan PRIVATE ${AFM_FAST})
target_include_directories(afm_scan PUBLIC ${AFM_ROOT}/libs/scan/include)
target_link_libraries(afm_scan PUBLIC afm_loop afm_control afm_recording afm_physics afm_signal afm_core)

set(AFM_JOBS_SRC queue admission wire store memory_store)
list(TRANSFORM AFM_JOBS_SRC PREPEND ${AFM_ROOT}/libs/jobs/src/)
list(TRANSFORM AFM_JOBS_SRC APPEND .cpp)
add_library(afm_jobs STATIC ${AFM_JOBS_SRC})
target_compile_options(afm_jobs PRIVATE ${AFM_FAST})
target_include_directories(afm_jobs PUBLIC ${AFM_ROOT}/libs/jobs/include)
target_link_libraries(afm_jobs PUBLIC afm_scan afm_core)

# libs/doctor: its options and the request check only (no candidate is built to check them).
set(AFM_DOCTOR_SRC options request)
list(TRANSFORM AFM_DOCTOR_SRC PREPEND ${AFM_ROOT}/libs/doctor/src/)
list(TRANSFORM AFM_DOCTOR_SRC APPEND .cpp)
add_library(afm_doctor STATIC ${AFM_DOCTOR_SRC})
target_compile_options(afm_doctor PRIVATE ${AFM_FAST})
target_include_directories(afm_doctor PUBLIC ${AFM_ROOT}/libs/doctor/include)
target_link_libraries(afm_doctor PUBLIC afm_recording afm_physics afm_signal afm_core)

# libs/web (the web view's routing, checks and event encoding; web_fuzz).
add_subdirectory(${AFM_ROOT}/libs/web libs/web)
target_compile_options(afm_web PRIVATE ${AFM_FAST})

set(AFM_FUZZ_TARGETS job profile recording scan_handlers plant_handlers controller_handlers tuner_handlers web)
foreach(t ${AFM_FUZZ_TARGETS})
  add_executable(${t}_fuzz ${t}_fuzz.cpp)
  target_link_libraries(${t}_fuzz PRIVATE afm_jobs afm_scan afm_core)
  target_compile_options(${t}_fuzz PRIVATE ${AFM_FAST})
  target_compile_definitions(${t}_fuzz PRIVATE AFM_SOURCE_DIR="${AFM_ROOT}")
  target_link_options(${t}_fuzz PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(tuner_handlers_fuzz PRIVATE afm_doctor)
target_link_libraries(web_fuzz PRIVATE afm_web)
