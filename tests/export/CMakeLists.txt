# The export to C99 (docs/export.md). test_export_host: the host proof in every build (the
# generated C compiled with the system C compiler, and with the sanitizers in a sanitizer
# build). test_export_targets: the Cortex-M4F build run under qemu-system-arm and the ARM64
# runtime under qemu-aarch64, in the Release pass only (the cross tools come from
# scripts/setup.sh; the tests fail when they are missing).
set(EPC_EXPORT_WORK ${CMAKE_CURRENT_BINARY_DIR}/work)
file(MAKE_DIRECTORY ${EPC_EXPORT_WORK})
function(epc_export_test name)
  add_executable(${name} ${name}.cpp)
  if(EPC_TEST_PCH)
    target_precompile_headers(${name} REUSE_FROM epc_test_pch)
  endif()
  epc_test_target_setup(${name})
  target_link_libraries(${name} PRIVATE GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE EPC_C_COMPILER="${CMAKE_C_COMPILER}"
    EPC_CXX_COMPILER="${CMAKE_CXX_COMPILER}" EPC_EXPORT_WORK="${EPC_EXPORT_WORK}"
    EPC_CLI="$<TARGET_FILE:epc>")
  add_dependencies(${name} epc)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS export TIMEOUT 300)
endfunction()
if(TARGET epc_compiler AND TARGET epc)
  epc_export_test(test_export_host)
endif()
if(TARGET epc_compiler AND TARGET epc AND NOT EPC_SANITIZE)
  epc_export_test(test_export_targets)
  target_compile_definitions(test_export_targets PRIVATE
    EPC_EIGEN_INCLUDE="$<JOIN:$<TARGET_PROPERTY:Eigen3::Eigen,INTERFACE_INCLUDE_DIRECTORIES>, -I>")
endif()
# The measurements of docs/RESULTS.md on any outer-loop artifact; not built by default.
if(TARGET epc_compiler AND TARGET epc_io)
  add_executable(export_bars EXCLUDE_FROM_ALL export_bars.cpp)
  epc_test_target_setup(export_bars)
  target_compile_definitions(export_bars PRIVATE EPC_C_COMPILER="${CMAKE_C_COMPILER}")
endif()
