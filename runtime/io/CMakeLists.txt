# epc::io — writes and loads controller-database artifacts (HDF5). A separate target so
# that a vehicle can embed the core (epc::core, Eigen only) without HDF5.
find_package(HDF5 REQUIRED COMPONENTS C)
# The generator needs the standard library only; Debian's interpreter is preferred because
# it also has h5py and numpy, which the tests' independent reader uses.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter)

# The schema is code: the reader's and writer's tables are generated from the JSON.
set(EPC_SCHEMA_JSON ${PROJECT_SOURCE_DIR}/schema/artifact_v1.json)
set(EPC_SCHEMA_GENERATOR ${PROJECT_SOURCE_DIR}/schema/generate_schema.py)
set(EPC_SCHEMA_OUT ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${EPC_SCHEMA_OUT}/epc/io/detail/schema_v1_ids.hpp ${EPC_SCHEMA_OUT}/schema_v1_tables.cpp
  COMMAND Python3::Interpreter ${EPC_SCHEMA_GENERATOR} --schema ${EPC_SCHEMA_JSON}
    --out-dir ${EPC_SCHEMA_OUT}
  DEPENDS ${EPC_SCHEMA_JSON} ${EPC_SCHEMA_GENERATOR}
  COMMENT "Generating the artifact schema tables from schema/artifact_v1.json"
  VERBATIM)

# epc::files — the rules by which every tool reads its input files and writes its outputs
# (epc/io/output_file.hpp). POSIX and the standard library only, so that the learner
# snapshots (Boost) use the same rules without HDF5.
add_library(epc_files STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/output_file.cpp)
add_library(epc::files ALIAS epc_files)
set_target_properties(epc_files PROPERTIES EXPORT_NAME files POSITION_INDEPENDENT_CODE ON)
target_include_directories(epc_files PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(epc_files PRIVATE $<BUILD_INTERFACE:epc_warnings>)
target_compile_features(epc_files PUBLIC cxx_std_17)

file(GLOB EPC_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM EPC_IO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/output_file.cpp)
add_library(epc_io STATIC ${EPC_IO_SOURCES} ${EPC_SCHEMA_OUT}/schema_v1_tables.cpp)
add_library(epc::io ALIAS epc_io)
set_target_properties(epc_io PROPERTIES EXPORT_NAME io POSITION_INDEPENDENT_CODE ON)
target_include_directories(epc_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${EPC_SCHEMA_OUT})
target_link_libraries(epc_io PUBLIC epc::core epc::files PRIVATE HDF5::HDF5
  $<BUILD_INTERFACE:epc_warnings>)
target_compile_features(epc_io PUBLIC cxx_std_17)
target_compile_definitions(epc_io PRIVATE EPC_IO_VERSION="${PROJECT_VERSION}")

install(TARGETS epc_files EXPORT epcFilesTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT epcFilesTargets NAMESPACE epc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
install(TARGETS epc_io EXPORT epcIoTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT epcIoTargets NAMESPACE epc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
install(DIRECTORY include/epc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${EPC_SCHEMA_JSON} DESTINATION ${CMAKE_INSTALL_DATADIR}/epc/schema)

# Tests that craft damaged artifacts edit them with the HDF5 C API and need its headers.
# Not installed.
# They also run the schema tools with this interpreter.
add_library(epc_io_hdf5 INTERFACE)
target_link_libraries(epc_io_hdf5 INTERFACE epc_io HDF5::HDF5)
target_compile_definitions(epc_io_hdf5 INTERFACE EPC_PYTHON3="${Python3_EXECUTABLE}")
