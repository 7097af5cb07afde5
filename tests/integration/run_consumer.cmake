# Installs the build tree into a fresh prefix, then configures, builds and runs the
# consumer project against it: the consumer check, then the onboard loop on an artifact
# written by make_artifact. Any failing step fails the test.
file(REMOVE_RECURSE ${EPC_WORK_DIR})
set(prefix ${EPC_WORK_DIR}/prefix)
function(run)
  execute_process(COMMAND ${ARGV} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGV}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
run(${CMAKE_COMMAND} --install ${EPC_BUILD_DIR} --prefix ${prefix})
run(${CMAKE_COMMAND} -S ${EPC_CONSUMER_SOURCE} -B ${EPC_WORK_DIR}/build
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_CXX_COMPILER=${EPC_CXX_COMPILER}
    -DCMAKE_BUILD_TYPE=Release -DEPC_EXAMPLES_DIR=${EPC_EXAMPLES_DIR})
run(${CMAKE_COMMAND} --build ${EPC_WORK_DIR}/build -j2)
run(${EPC_WORK_DIR}/build/epc_consumer)
run(${EPC_MAKE_ARTIFACT} ${EPC_WORK_DIR}/outer.h5)
run(${EPC_WORK_DIR}/build/onboard_loop ${EPC_WORK_DIR}/outer.h5 outer 300)

# The core alone: configured with COMPONENTS core, built, run, and its link line free of
# HDF5, Boost and the thread library (the makefile generator writes the line to link.txt).
set(core ${EPC_WORK_DIR}/core)
run(${CMAKE_COMMAND} -S ${EPC_CONSUMER_SOURCE} -B ${core} -G "Unix Makefiles"
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_CXX_COMPILER=${EPC_CXX_COMPILER}
    -DCMAKE_BUILD_TYPE=Release -DEPC_CORE_ONLY=ON)
run(${CMAKE_COMMAND} --build ${core} -j2)
run(${core}/epc_consumer)
file(READ ${core}/CMakeFiles/epc_consumer.dir/link.txt link_line)
string(TOLOWER "${link_line}" link_lower)
foreach(forbidden hdf5 boost pthread threads)
  string(FIND "${link_lower}" "${forbidden}" at)
  if(NOT at EQUAL -1)
    message(FATAL_ERROR "COMPONENTS core links ${forbidden}: ${link_line}")
  endif()
endforeach()
string(FIND "${link_line}" "libepc_core" at)
if(at EQUAL -1)
  message(FATAL_ERROR "COMPONENTS core does not link libepc_core: ${link_line}")
endif()
message(STATUS "core link line: ${link_line}")
