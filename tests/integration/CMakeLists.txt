# An out-of-tree project consumes the installed package with find_package(epc): the
# consumer check and the minimal onboard loop of runtime/examples, which loads an
# artifact written by make_artifact. Skipped in sanitizer builds: the installed library
# would carry the sanitizer runtime.
if(NOT EPC_SANITIZE AND TARGET epc_io AND TARGET epc_compiler)
  add_executable(make_artifact make_artifact.cpp)
  target_link_libraries(make_artifact PRIVATE epc_compiler epc_io epc_warnings)
  target_compile_definitions(make_artifact PRIVATE EPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME Integration.InstalledPackageConsumer
    COMMAND ${CMAKE_COMMAND}
      -DEPC_BUILD_DIR=${PROJECT_BINARY_DIR}
      -DEPC_CONSUMER_SOURCE=${PROJECT_SOURCE_DIR}/tests/consumer
      -DEPC_EXAMPLES_DIR=${PROJECT_SOURCE_DIR}/runtime/examples
      -DEPC_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
      -DEPC_CXX_COMPILER=${CMAKE_CXX_COMPILER}
      -DEPC_MAKE_ARTIFACT=$<TARGET_FILE:make_artifact>
      -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
  set_tests_properties(Integration.InstalledPackageConsumer PROPERTIES LABELS integration
    TIMEOUT 600)
endif()

# End-to-end checks of the epc build/merge contracts (determinism, kill -9 and signal
# checkpoints with --resume, shards and merge, config errors, help, the summary) on the small
# test config. One entry per mode, each well under two minutes even in a sanitizer build;
# they share no files (each mode cleans and uses build_cli/MODE).
if(TARGET epc)
  foreach(mode IN ITEMS determinism interrupt shards errors references grow mpi mpi_faults)
    string(SUBSTRING ${mode} 0 1 first)
    string(TOUPPER ${first} first)
    string(SUBSTRING ${mode} 1 -1 rest)
    string(REPLACE "_f" "F" rest ${rest})  # mpi_faults -> MpiFaults
    add_test(NAME Integration.BuildCli.${first}${rest}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_build_cli.sh $<TARGET_FILE:epc>
        ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/build_cli ${mode})
    set_tests_properties(Integration.BuildCli.${first}${rest} PROPERTIES LABELS integration
      TIMEOUT 600)
  endforeach()
  # OpenMPI keeps its runtime's allocations to the end of the process: a leak report there
  # says nothing about epc (the other sanitizer checks stay on).
  set_tests_properties(Integration.BuildCli.Mpi Integration.BuildCli.MpiFaults PROPERTIES
    ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
endif()

# epc report end to end: the JSON against an independent recount from the tick logs, CSV and
# folder evaluation sets, a strategy comparison, and report.html rendered by headless
# Chromium; epc validate gates the small database the test builds, as a user's CI would.
# Integration.Report.FullState and .Cascaded do the same for the other two kinds of build.
if(TARGET epc)
  add_test(NAME Integration.Report
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_report.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/report)
  set_tests_properties(Integration.Report PROPERTIES LABELS integration TIMEOUT 600)
  foreach(mode IN ITEMS full_state cascaded)
    if(mode STREQUAL full_state)
      set(name FullState)
    else()
      set(name Cascaded)
    endif()
    add_test(NAME Integration.Report.${name}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_report.sh $<TARGET_FILE:epc>
        ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/report ${mode})
    set_tests_properties(Integration.Report.${name} PROPERTIES LABELS integration TIMEOUT 600)
  endforeach()
endif()

# epc experiment end to end: the committed experiment files (report chapter 2, section 3.3.1)
# in short form, their qualitative results, database = exact MPC, and errors.
if(TARGET epc)
  add_test(NAME Integration.Experiment
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_experiment.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/experiment)
  set_tests_properties(Integration.Experiment PROPERTIES LABELS integration TIMEOUT 600)
endif()

# Robust EPC and the learners end to end (short forms of the committed experiments): the
# robust loops keep the true state inside the bounds, the robust database equals the exact
# robust MPC, every learner cuts the windy-circle error, snapshots carry a model to the next
# flight, and bad blocks exit 2.
if(TARGET epc)
  add_test(NAME Integration.RobustLearning
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_robust_learning.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/robust_learning)
  set_tests_properties(Integration.RobustLearning PROPERTIES LABELS integration TIMEOUT 600)
endif()

# Growth in flight (Alg. 1) through epc simulate --grow: coverage of the second half, the grown
# artifact validating and reproducible, growth from an artifact under a size limit, errors.
if(TARGET epc)
  add_test(NAME Integration.GrowCli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_grow_cli.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/grow_cli)
  set_tests_properties(Integration.GrowCli PROPERTIES LABELS integration TIMEOUT 300)
endif()

# epc tune end to end: PD gains on the default config, the written problem config against an
# independent recomputation of its LQR gain and through epc simulate, bad options, the
# inner-loop and full-state models.
if(TARGET epc)
  add_test(NAME Integration.TuneCli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_tune_cli.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/tune_cli)
  set_tests_properties(Integration.TuneCli PROPERTIES LABELS integration TIMEOUT 300)
endif()

# epc wind-field end to end: the committed diagonal-wind file (report section 4.3) on a grid,
# a hand-computed point, seeded noise, and config and option errors that write nothing.
if(TARGET epc)
  add_test(NAME Integration.WindCli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_wind_cli.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/wind_cli)
  set_tests_properties(Integration.WindCli PROPERTIES LABELS integration TIMEOUT 120)
endif()

# epc mission end to end (docs/mission.md): both committed missions under the MPC and EPC,
# mission.json against the bars of issue 19, the two EPC drivers bitwise equal, a repeat
# byte-identical, and bad input refused before any flight with nothing written (a few seconds).
if(TARGET epc)
  add_test(NAME Integration.MissionCli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_mission_cli.sh $<TARGET_FILE:epc>
      ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/mission_cli)
  set_tests_properties(Integration.MissionCli PROPERTIES LABELS integration TIMEOUT 300)
endif()

# The slowest tests start first, so that `ctest -j` packs the short ones around them: a fresh
# clone has no timing history for CTest to schedule by, and under the sanitizers these few take
# 30-90 s each.
foreach(t Integration.BuildCli.Mpi Integration.BuildCli.MpiFaults
    Integration.BuildCli.Interrupt Integration.Experiment Integration.Report
    Integration.BuildCli.Determinism Integration.RobustLearning Integration.BuildCli.Errors
    Integration.BuildCli.Shards)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES COST 1000)
  endif()
endforeach()
