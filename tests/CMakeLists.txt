# Every tests/<lib>/*_test.cpp becomes one GoogleTest executable.
file(GLOB_RECURSE AFM_TEST_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${AFM_TEST_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE afm_security afm_jobs afm_tune afm_scan afm_loop afm_recording afm_doctor afm_control afm_physics afm_signal afm_core GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE AFM_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
                             AFM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" AFM_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  if(src MATCHES "/transport/" OR src MATCHES "/system/load" OR src MATCHES "/system/shm_bounds" OR src MATCHES "/system/security")
    # load_test: its clients speak DDS themselves; shm_bounds_test: iceoryx ports in the test
    target_link_libraries(${name} PRIVATE afm_transport)
  endif()
  if(src MATCHES "/web/")
    target_link_libraries(${name} PRIVATE afm_web)  # the web view's pure part (libs/web)
  endif()
  if(src MATCHES "/system/web")
    target_link_libraries(${name} PRIVATE PkgConfig::CPPHTTPLIB)  # an HTTP client of `afm web`
  endif()
  if(src MATCHES "/system/")
    # Real processes around one RouDi per machine: one such test at a time.
    add_dependencies(${name} afm afm-plant afm-controller afm-scan afm-tuner afm-external-controller afm-cyclone-client
                     afm-cyclone-controller afm-shm-probe)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 RESOURCE_LOCK afm_instrument)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endforeach()

# A process that tries the sample plane as another user (tests/system/security_test.cpp).
add_executable(afm-shm-probe system/shm_probe.cpp)
target_include_directories(afm-shm-probe PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(afm-shm-probe PRIVATE iceoryx_posh::iceoryx_posh iceoryx_hoofs::iceoryx_hoofs)
set_target_properties(afm-shm-probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

# Behaviour preserved through the redesign (issue 10): `afm sim` of every job in examples/jobs and
# tests/data/jobs writes byte-identical files to commit 87088b6. The reference hashes were recorded
# with that commit's binary on this machine kind (x86-64, Debian 12 glibc/libm; jobs added later,
# such as tests/data/jobs/medium-steps.json, were recorded with the same binary); a libm of another
# CPU dispatch may differ in the last bit of transcendental functions. Exception: the files of
# tests/data/jobs/small-variable-creep-record.json were re-recorded (with this tree's binary) when
# its profile thesis-rig-creep got the calibrated creep and drift of issue 13; they are pinned from then on.
add_test(NAME sim_byte_identity_87088b6
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/sim_hashes.sh $<TARGET_FILE:afm>
                 ${CMAKE_CURRENT_SOURCE_DIR}/data/sim-hashes-87088b6.txt)
set_tests_properties(sim_byte_identity_87088b6 PROPERTIES TIMEOUT 600)

# `afm sweep --engine slurm` on a single-node Slurm cluster the test configures, starts and stops
# (issue 15): its table equals the local engine's, a killed task is retried, Ctrl-C / resume /
# `afm sweep cancel`. Needs root and Debian's slurmctld, slurmd, slurm-client and munge
# (deploy/setup.sh); without them it fails, never skips.
add_test(NAME slurm_sweep COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scan/slurm_sweep.sh $<TARGET_FILE:afm> ${CMAKE_CURRENT_SOURCE_DIR}/data)
set_tests_properties(slurm_sweep PROPERTIES TIMEOUT 300)

# The tree's C++ follows .clang-format (issue 10): clang-format-14 --dry-run -Werror over every
# tracked .cpp/.hpp/.h (deploy/check-format.sh; `deploy/check-format.sh --fix` formats in place).
add_test(NAME format_check COMMAND bash ${CMAKE_SOURCE_DIR}/deploy/check-format.sh)

# The libFuzzer targets (issue 11, tests/fuzz/): built as a project of their own with clang++-14
# (ASan + UBSan) into build/fuzz, every committed corpus and crasher input replayed, then each
# target fuzzed 10 s with -seed=1 (tests/fuzz/run.sh --ci). No clang: the test fails, never skips.
add_test(NAME fuzz_ci COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run.sh --ci)
# COST: started first, beside the serial system tests (the longest single test of the suite).
set_tests_properties(fuzz_ci PROPERTIES TIMEOUT 1800 COST 100000 ENVIRONMENT "AFM_FUZZ_BUILD=${CMAKE_BINARY_DIR}/fuzz;AFM_NUMERICS_BUILD=${CMAKE_BINARY_DIR}")

# The dependency rules (tests/rules/include_rules_test.cpp) also check what the ruled targets
# link: their afm_* link closure, as "target=dep,dep target=...".
function(afm_link_closure target out)
  set(seen "")
  set(todo ${target})
  while(todo)
    list(POP_FRONT todo t)
    get_target_property(type ${t} TYPE)
    if(type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(deps ${t} INTERFACE_LINK_LIBRARIES)
    else()
      get_target_property(deps ${t} LINK_LIBRARIES)
    endif()
    foreach(d IN LISTS deps)
      if(d MATCHES "^afm_" AND TARGET ${d} AND NOT d IN_LIST seen)
        list(APPEND seen ${d})
        list(APPEND todo ${d})
      endif()
    endforeach()
  endwhile()
  list(SORT seen)
  list(JOIN seen "," joined)
  set(${out} "${joined}" PARENT_SCOPE)
endfunction()
set(afm_closure "")
foreach(t afm_transport afm_scan afm_recording afm_loop afm_control afm-plant afm-scan afm-controller)
  afm_link_closure(${t} deps)
  string(APPEND afm_closure "${t}=${deps} ")
endforeach()
target_compile_definitions(include_rules_test PRIVATE "AFM_LINK_CLOSURE=\"${afm_closure}\"")
