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
