# epc::runtime — the onboard core. Depends on Eigen only; no exceptions or heap use on
# the query path. Artifact loading (HDF5) lives in a separate target.
file(GLOB_RECURSE EPC_RUNTIME_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(epc_runtime ${EPC_RUNTIME_SOURCES})
add_library(epc::runtime ALIAS epc_runtime)
set_target_properties(epc_runtime PROPERTIES UNITY_BUILD ${EPC_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 12)
set_target_properties(epc_runtime PROPERTIES EXPORT_NAME runtime POSITION_INDEPENDENT_CODE ON)
target_include_directories(epc_runtime PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(epc_runtime PUBLIC Eigen3::Eigen PRIVATE $<BUILD_INTERFACE:epc_warnings>)
target_compile_features(epc_runtime PUBLIC cxx_std_17)

install(TARGETS epc_runtime EXPORT epcTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/epc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# Artifact writing and loading (HDF5), kept out of the core.
add_subdirectory(io)
# Learner snapshots (Boost.Serialization), kept out of the core too.
add_subdirectory(snapshot)
