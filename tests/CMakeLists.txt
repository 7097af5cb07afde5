find_package(GTest REQUIRED)
include(GoogleTest)

# Every tests/unit/test_*.cpp is one GoogleTest executable registered with CTest.
# Tests that need an independent reference (Ipopt, YAML configs) link epc::compiler.
add_library(epc_test_support OBJECT support/alloc_counter.cpp)
target_include_directories(epc_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
if(EPC_SANITIZE)
  target_compile_definitions(epc_test_support PUBLIC EPC_SANITIZED)
endif()

# The third-party headers every test includes (GoogleTest, Eigen, the standard library) are
# parsed once per build into a precompiled header that every test reuses, instead of once per
# test executable (a test is one source file): about 3 s less per test. The header is built
# by epc_test_pch, which has the tests' compile flags (the same libraries and definitions).
option(EPC_TEST_PCH "Precompile the tests' common third-party headers" ON)
function(epc_test_target_setup name)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE epc::runtime epc_test_support GTest::gtest epc_warnings)
  if(TARGET epc_compiler)
    target_link_libraries(${name} PRIVATE epc_compiler)
  endif()
  if(TARGET epc_io)
    target_link_libraries(${name} PRIVATE epc_io)
  endif()
  target_link_libraries(${name} PRIVATE epc_snapshot)
  target_compile_definitions(${name} PRIVATE EPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()
if(EPC_TEST_PCH)
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/epc_test_pch.cpp "// precompiled-header donor\n")
  add_library(epc_test_pch OBJECT ${CMAKE_CURRENT_BINARY_DIR}/epc_test_pch.cpp)
  epc_test_target_setup(epc_test_pch)
  target_precompile_headers(epc_test_pch PRIVATE <gtest/gtest.h> <Eigen/Dense> <algorithm>
    <cmath> <memory> <random> <string> <vector>)
endif()

file(GLOB EPC_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.cpp)
# What marks a test as needing the compiler: a compiler header, or a support header that
# includes one.
set(EPC_COMPILER_INCLUDE
  "#include \"(epc/compiler/|\\.\\./\\.\\./compiler/|support/problems\\.hpp|support/flights\\.hpp)")
foreach(src ${EPC_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  # The runtime alone (EPC_BUILD_COMPILER=OFF) builds and runs the tests that need nothing of
  # the compiler: those that include no compiler header.
  if(NOT TARGET epc_compiler)
    file(STRINGS ${src} compiler_includes REGEX "${EPC_COMPILER_INCLUDE}")
    if(compiler_includes)
      continue()
    endif()
  endif()
  add_executable(${name} ${src})
  if(EPC_TEST_PCH)
    target_precompile_headers(${name} REUSE_FROM epc_test_pch)
  endif()
  # Tests that need an independent reference (Ipopt, YAML configs) use epc_compiler; artifact io
  # is epc_io, and the artifact tests also edit files with the HDF5 C API.
  epc_test_target_setup(${name})
  target_link_libraries(${name} PRIVATE GTest::gtest_main)
  if(TARGET epc_io AND name MATCHES "^test_artifact")
    target_link_libraries(${name} PRIVATE epc_io_hdf5)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
  # Tests of concurrent code also carry the label `threads`: scripts/test.sh builds and runs
  # only those under ThreadSanitizer. gtest_discover_tests flattens a list given in
  # PROPERTIES, so the labels are set at CTest time, after the discovered tests (listed in
  # ${name}_TESTS) are defined.
  if(name MATCHES "^(test_threads|test_learning)$")
    set(labels_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
    file(WRITE ${labels_file} "if(DEFINED ${name}_TESTS)\n"
      "  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"unit;threads\")\nendif()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${labels_file})
  endif()
endforeach()
# Validate.TheCliExitsWithTheVerdict runs the epc binary beside the tests: building the test
# builds it.
if(TARGET test_validate AND TARGET epc)
  add_dependencies(test_validate epc)
endif()

add_subdirectory(integration)
add_subdirectory(adversarial)
# The include layering of docs/architecture.md over compiler/ and runtime/: fails on an include
# from a lower layer to a higher one (tests/architecture/check_layers.py). Sources only, so in
# every configuration.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME Architecture.IncludeLayers
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/architecture/check_layers.py
    ${PROJECT_SOURCE_DIR})
set_tests_properties(Architecture.IncludeLayers PROPERTIES LABELS architecture TIMEOUT 60)
if(TARGET epc_compiler)
  add_subdirectory(export)
endif()
if(EPC_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(EPC_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB EPC_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_*.cpp)
  foreach(src ${EPC_BENCHES})
    get_filename_component(name ${src} NAME_WE)
    if(NOT TARGET epc_compiler)
      file(STRINGS ${src} compiler_includes REGEX "${EPC_COMPILER_INCLUDE}")
      if(compiler_includes)
        continue()
      endif()
    endif()
    add_executable(${name} ${src})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${name} PRIVATE epc::runtime epc_snapshot benchmark::benchmark epc_warnings)
    if(TARGET epc_compiler)
      target_link_libraries(${name} PRIVATE epc_compiler)
    endif()
    if(TARGET epc_io)
      target_link_libraries(${name} PRIVATE epc_io)
    endif()
    target_compile_definitions(${name} PRIVATE EPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endforeach()
endif()
