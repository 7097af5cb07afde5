# The offline side: configs, independent reference solvers, exploration, the epc CLI.
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Boost REQUIRED COMPONENTS serialization)
find_package(Threads REQUIRED)
# SuiteSparse 5.x (Debian 12) ships no CMake config: UMFPACK and the libraries it needs,
# found by hand (the Markov-chain analysis of a report solves its sparse systems with it).
find_path(EPC_UMFPACK_INCLUDE_DIR umfpack.h PATH_SUFFIXES suitesparse)
foreach(lib umfpack cholmod amd colamd suitesparseconfig)
  find_library(EPC_SUITESPARSE_${lib} ${lib})
  if(NOT EPC_SUITESPARSE_${lib})
    message(FATAL_ERROR "SuiteSparse library ${lib} not found (libsuitesparse-dev)")
  endif()
  list(APPEND EPC_SUITESPARSE_LIBRARIES ${EPC_SUITESPARSE_${lib}})
endforeach()
if(NOT EPC_UMFPACK_INCLUDE_DIR)
  message(FATAL_ERROR "umfpack.h not found (libsuitesparse-dev)")
endif()
add_library(epc_suitesparse INTERFACE)
target_include_directories(epc_suitesparse SYSTEM INTERFACE ${EPC_UMFPACK_INCLUDE_DIR})
target_link_libraries(epc_suitesparse INTERFACE ${EPC_SUITESPARSE_LIBRARIES})

file(GLOB_RECURSE EPC_COMPILER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER EPC_COMPILER_SOURCES EXCLUDE REGEX ".*/src/cli/.*")
add_library(epc_compiler ${EPC_COMPILER_SOURCES})
add_library(epc::compiler ALIAS epc_compiler)
set_target_properties(epc_compiler PROPERTIES UNITY_BUILD ${EPC_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 12)
# The two Ipopt front ends declare `using Ipopt::Index` (an int) in their unnamed namespace; in a
# unity batch that declaration would leak into the files compiled after them, where `Index` must
# be Eigen's. They compile on their own.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/ipopt_qp.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/tune/gain_fit.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_include_directories(epc_compiler PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# yaml-cpp's config names its target yaml-cpp (0.7) or yaml-cpp::yaml-cpp (newer).
if(TARGET yaml-cpp::yaml-cpp)
  set(EPC_YAML_TARGET yaml-cpp::yaml-cpp)
else()
  set(EPC_YAML_TARGET yaml-cpp)
endif()
target_link_libraries(epc_compiler PUBLIC epc::runtime epc::io epc::snapshot PkgConfig::IPOPT ${EPC_YAML_TARGET}
  Threads::Threads PRIVATE Boost::serialization epc_suitesparse epc_warnings)

file(GLOB EPC_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/*.cpp)
add_executable(epc ${EPC_CLI_SOURCES})
target_link_libraries(epc PRIVATE epc_compiler epc::io CLI11::CLI11 epc_warnings)
# Cluster builds (cli/mpi_build.cpp): only the command line links MPI; without it, an epc
# started as one of several ranks says so and stops.
if(EPC_WITH_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  target_link_libraries(epc PRIVATE MPI::MPI_CXX)
  target_compile_definitions(epc PRIVATE EPC_WITH_MPI)
endif()
# One translation unit for the command-line front end (EPC_UNITY_BUILD): every file of it
# includes the header-only CLI11, whose inline code is otherwise compiled once per file.
set_target_properties(epc PROPERTIES UNITY_BUILD ${EPC_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 0)
target_compile_definitions(epc PRIVATE EPC_VERSION_STRING="${PROJECT_VERSION}")
# The report's figure script (report/report_files.cpp runs it): installed, else the source's.
target_compile_definitions(epc_compiler PRIVATE
  EPC_SOURCE_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scripts"
  EPC_INSTALLED_SCRIPTS_DIR="${CMAKE_INSTALL_FULL_DATADIR}/epc/scripts")
install(FILES ${PROJECT_SOURCE_DIR}/scripts/report_html.py
  ${PROJECT_SOURCE_DIR}/scripts/mission_figures.py
  DESTINATION ${CMAKE_INSTALL_DATADIR}/epc/scripts)
install(TARGETS epc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
