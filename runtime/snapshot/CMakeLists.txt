# epc::snapshot — learner snapshots (Boost.Serialization): a learned model written at the end
# of a flight and loaded for the next one. A separate target so that the core (epc::core)
# stays Eigen-only.
find_package(Boost REQUIRED COMPONENTS serialization)

file(GLOB EPC_SNAPSHOT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(epc_snapshot STATIC ${EPC_SNAPSHOT_SOURCES})
add_library(epc::snapshot ALIAS epc_snapshot)
set_target_properties(epc_snapshot PROPERTIES EXPORT_NAME snapshot POSITION_INDEPENDENT_CODE ON)
target_include_directories(epc_snapshot PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(epc_snapshot PUBLIC epc::learn epc::files PRIVATE Boost::serialization
  $<BUILD_INTERFACE:epc_warnings>)
target_compile_features(epc_snapshot PUBLIC cxx_std_17)

install(TARGETS epc_snapshot EXPORT epcSnapshotTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT epcSnapshotTargets NAMESPACE epc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
install(DIRECTORY include/epc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
