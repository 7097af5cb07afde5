# The Python module's tests (pytest, Debian's python3-pytest), one CTest entry per file. They
# run Debian's interpreter on the module in ${CMAKE_BINARY_DIR}/python and compare it with
# independent truths: query_truth (the C++ runtime alone), the epc CLI's output and h5py's
# reading of the artifact. A missing pytest or numpy fails them (the test command installs
# both). Configured only with EPC_BUILD_PYTHON, which the sanitizer trees do not set.
add_executable(query_truth query_truth.cpp)
target_link_libraries(query_truth PRIVATE epc::runtime epc_io epc_warnings)

# The small database every file tests, built once by the CLI (a CTest fixture).
set(EPC_PYTHON_ARTIFACT ${CMAKE_CURRENT_BINARY_DIR}/ci_small.h5)
add_test(NAME Python.BuildDatabase
  COMMAND $<TARGET_FILE:epc> build ${PROJECT_SOURCE_DIR}/datasets/configs/ci_small.yaml
    -o ${EPC_PYTHON_ARTIFACT} --threads 1 -q)
set_tests_properties(Python.BuildDatabase PROPERTIES LABELS python TIMEOUT 300
  FIXTURES_SETUP epc_python_database ENVIRONMENT SOURCE_DATE_EPOCH=1700000000)

file(GLOB EPC_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
foreach(file ${EPC_PYTHON_TESTS})
  get_filename_component(stem ${file} NAME_WE)
  string(REGEX REPLACE "^test_" "" stem ${stem})
  string(SUBSTRING ${stem} 0 1 first)
  string(TOUPPER ${first} first)
  string(SUBSTRING ${stem} 1 -1 rest)
  set(name Python.${first}${rest})
  add_test(NAME ${name}
    COMMAND ${EPC_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
      --basetemp=${CMAKE_CURRENT_BINARY_DIR}/work_${stem} ${file}
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES LABELS python TIMEOUT 300
    FIXTURES_REQUIRED epc_python_database
    ENVIRONMENT "EPC_TEST_ARTIFACT=${EPC_PYTHON_ARTIFACT};PYTHONPATH=${CMAKE_BINARY_DIR}/python;EPC_CLI=$<TARGET_FILE:epc>;EPC_QUERY_TRUTH=$<TARGET_FILE:query_truth>;EPC_SOURCE_DIR=${PROJECT_SOURCE_DIR};EPC_BUILD_DIR=${CMAKE_BINARY_DIR};MPLBACKEND=Agg")
endforeach()
