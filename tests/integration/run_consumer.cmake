# Installs the build tree into a fresh prefix, then configures, builds and runs the
# consumer project against it. Any failing step fails the test.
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
    -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build ${EPC_WORK_DIR}/build -j2)
run(${EPC_WORK_DIR}/build/epc_consumer)
