# The onboard runtime, as components a vehicle links one by one (docs/architecture.md,
# "Runtime components"):
#   epc::core     dynamics, MPC, QP, parameter formers, the database and its query: Eigen only,
#                 no heap use or exception on the query path
#   epc::growth   growing a database: the builder and the learning worker (Alg. 1, a std::thread)
#   epc::learn    model learners (Luenberger, LWPR, ISSGPR) that feed c~ (chapter 4)
#   epc::robust   constraint tightening (section 3.2)
#   epc::flight   the onboard flight stack: controllers, trajectory manager (chapter 5)
#   epc::io       artifact writing and loading (HDF5)        (io/)
#   epc::snapshot learner snapshots (Boost.Serialization)     (snapshot/)
#   epc::runtime  all of the first five, for consumers that want everything but the files
find_package(Threads REQUIRED)

set(EPC_RUNTIME_SRC ${CMAKE_CURRENT_SOURCE_DIR}/src)

# epc_runtime_component(NAME SOURCES... [LINK targets...])
function(epc_runtime_component name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK" ${ARGN})
  add_library(epc_${name} ${ARG_SOURCES})
  add_library(epc::${name} ALIAS epc_${name})
  set_target_properties(epc_${name} PROPERTIES UNITY_BUILD ${EPC_UNITY_BUILD}
    UNITY_BUILD_BATCH_SIZE 12 EXPORT_NAME ${name} POSITION_INDEPENDENT_CODE ON)
  target_include_directories(epc_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${EPC_RUNTIME_SRC})
  target_link_libraries(epc_${name} PUBLIC Eigen3::Eigen ${ARG_LINK}
    PRIVATE $<BUILD_INTERFACE:epc_warnings>)
  target_compile_features(epc_${name} PUBLIC cxx_std_17)
  string(SUBSTRING ${name} 0 1 first)
  string(TOUPPER ${first} first)
  string(SUBSTRING ${name} 1 -1 rest)
  install(TARGETS epc_${name} EXPORT epc${first}${rest}Targets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT epc${first}${rest}Targets NAMESPACE epc::
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
endfunction()

# Every source of a folder belongs to one component; growth takes two files of db/.
file(GLOB EPC_CORE_SOURCES CONFIGURE_DEPENDS
  ${EPC_RUNTIME_SRC}/dynamics/*.cpp ${EPC_RUNTIME_SRC}/mpc/*.cpp ${EPC_RUNTIME_SRC}/qp/*.cpp
  ${EPC_RUNTIME_SRC}/control/*.cpp ${EPC_RUNTIME_SRC}/db/*.cpp)
set(EPC_GROWTH_SOURCES ${EPC_RUNTIME_SRC}/db/builder.cpp ${EPC_RUNTIME_SRC}/db/learning.cpp)
list(REMOVE_ITEM EPC_CORE_SOURCES ${EPC_GROWTH_SOURCES})
file(GLOB EPC_LEARN_SOURCES CONFIGURE_DEPENDS ${EPC_RUNTIME_SRC}/learn/*.cpp)
file(GLOB EPC_ROBUST_SOURCES CONFIGURE_DEPENDS ${EPC_RUNTIME_SRC}/robust/*.cpp)
file(GLOB EPC_FLIGHT_SOURCES CONFIGURE_DEPENDS ${EPC_RUNTIME_SRC}/flight/*.cpp)
# A source outside these folders would silently be left out of every component.
file(GLOB_RECURSE EPC_ALL_RUNTIME_SOURCES CONFIGURE_DEPENDS ${EPC_RUNTIME_SRC}/*.cpp)
list(REMOVE_ITEM EPC_ALL_RUNTIME_SOURCES ${EPC_CORE_SOURCES} ${EPC_GROWTH_SOURCES}
  ${EPC_LEARN_SOURCES} ${EPC_ROBUST_SOURCES} ${EPC_FLIGHT_SOURCES})
if(EPC_ALL_RUNTIME_SOURCES)
  message(FATAL_ERROR "runtime sources in no component: ${EPC_ALL_RUNTIME_SOURCES}")
endif()

epc_runtime_component(core SOURCES ${EPC_CORE_SOURCES})
epc_runtime_component(growth SOURCES ${EPC_GROWTH_SOURCES} LINK epc::core Threads::Threads)
epc_runtime_component(learn SOURCES ${EPC_LEARN_SOURCES} LINK epc::core)
epc_runtime_component(robust SOURCES ${EPC_ROBUST_SOURCES} LINK epc::core)
epc_runtime_component(flight SOURCES ${EPC_FLIGHT_SOURCES} LINK epc::core epc::growth)

add_library(epc_runtime INTERFACE)
add_library(epc::runtime ALIAS epc_runtime)
set_target_properties(epc_runtime PROPERTIES EXPORT_NAME runtime)
target_link_libraries(epc_runtime INTERFACE epc::core epc::growth epc::learn epc::robust
  epc::flight)
install(TARGETS epc_runtime EXPORT epcRuntimeTargets)
install(EXPORT epcRuntimeTargets NAMESPACE epc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
install(DIRECTORY include/epc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# Artifact writing and loading (HDF5), kept out of the core.
add_subdirectory(io)
# Learner snapshots (Boost.Serialization), kept out of the core too.
add_subdirectory(snapshot)
