# An out-of-tree project consumes the installed package with find_package(epc).
# Skipped in sanitizer builds: the installed library would carry the sanitizer runtime.
if(NOT EPC_SANITIZE)
  add_test(NAME Integration.InstalledPackageConsumer
    COMMAND ${CMAKE_COMMAND}
      -DEPC_BUILD_DIR=${PROJECT_BINARY_DIR}
      -DEPC_CONSUMER_SOURCE=${PROJECT_SOURCE_DIR}/tests/consumer
      -DEPC_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
      -DEPC_CXX_COMPILER=${CMAKE_CXX_COMPILER}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
  set_tests_properties(Integration.InstalledPackageConsumer PROPERTIES LABELS integration
    TIMEOUT 600)
endif()
