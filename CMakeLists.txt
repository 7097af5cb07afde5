cmake_minimum_required(VERSION 3.16)
# C is enabled because CMake's FindHDF5 needs it (artifact io target).
project(epc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(EPC_BUILD_COMPILER "Build the offline compiler and the epc CLI" ON)
option(EPC_BUILD_TESTS "Build the unit and integration tests" ON)
option(EPC_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
# Batches of sources per compiler invocation for the libraries and the CLI: the headers
# (Eigen, CLI11, yaml-cpp) are parsed and their inline code generated once per batch, not
# once per file, which cuts a full build by about a third. Turn off for quick incremental
# rebuilds of a single file.
option(EPC_WITH_MPI "epc build under mpirun: the ranks of one job explore one build (OpenMPI)" ON)
option(EPC_UNITY_BUILD "Compile the libraries and the CLI in unity batches" ON)
# The Python module `epc` (pybind11; docs/python.md). Needs the compiler; not with sanitizers.
option(EPC_BUILD_PYTHON "Build the Python module epc (pybind11)" OFF)
set(EPC_SANITIZE "" CACHE STRING "Sanitizers for every target: empty, address,undefined or thread")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Warnings and identical floating-point flags for runtime and compiler: a different
# rounding can move a parameter across a region boundary. No fast-math anywhere.
add_library(epc_warnings INTERFACE)
target_compile_options(epc_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -fno-fast-math>)

if(EPC_SANITIZE)
  add_compile_options(-fsanitize=${EPC_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${EPC_SANITIZE})
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Before the subdirectories: their install interfaces use CMAKE_INSTALL_INCLUDEDIR.
include(GNUInstallDirs)

add_subdirectory(runtime)
if(EPC_BUILD_COMPILER)
  add_subdirectory(compiler)
endif()
if(EPC_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(EPC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---- install / exported package ------------------------------------------------
include(CMakePackageConfigHelpers)
# Each component installs its own export set (runtime/CMakeLists.txt); epcConfig.cmake loads
# the requested ones with their dependencies.
configure_package_config_file(cmake/epcConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/epcConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/epcConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/epcConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/epcConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
