# The Python module `epc` (pybind11, docs/python.md): artifacts, the runtime's query and the
# compiler library's flights and validation from Python. Built into ${CMAKE_BINARY_DIR}/python
# (a package folder importable with PYTHONPATH=<build>/python, as the tests do) and installed
# beside the C++ package under EPC_PYTHON_INSTALL_DIR.
if(EPC_SANITIZE)
  # A sanitized extension needs the sanitizer runtime preloaded into the interpreter; the test
  # command builds and tests the module in its Release tree only.
  message(FATAL_ERROR "EPC_BUILD_PYTHON=ON with EPC_SANITIZE=${EPC_SANITIZE}: build the Python "
    "module in a tree without sanitizers")
endif()
if(NOT TARGET epc_compiler)
  message(FATAL_ERROR "EPC_BUILD_PYTHON=ON needs EPC_BUILD_COMPILER=ON (flights, validation)")
endif()
# Debian's interpreter (the one python3-pybind11, python3-numpy and python3-pytest belong to),
# also when another python3 comes first on PATH.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
set(EPC_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "The interpreter of the module")
# pybind11 takes the interpreter found above (its FindPython mode).
find_package(pybind11 CONFIG REQUIRED)

# The extension links the static compiler library into a shared object: position-independent
# code for it (the runtime components, epc_io, epc_files and epc_snapshot have it already).
# Only in trees that build the module; the generated arithmetic is the same.
set_target_properties(epc_compiler PROPERTIES POSITION_INDEPENDENT_CODE ON)

set(EPC_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/epc)
pybind11_add_module(epc_python MODULE NO_EXTRAS ${CMAKE_CURRENT_SOURCE_DIR}/src/module.cpp)
set_target_properties(epc_python PROPERTIES OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${EPC_PYTHON_PACKAGE_DIR})
target_link_libraries(epc_python PRIVATE epc_compiler epc_io epc_warnings)
# The static libraries' symbols stay inside the extension.
target_link_options(epc_python PRIVATE -Wl,--exclude-libs,ALL)

# The pure-Python part of the package and its type stubs, copied next to the extension.
set(EPC_PYTHON_FILES __init__.py __init__.pyi _core.pyi py.typed)
foreach(f ${EPC_PYTHON_FILES})
  add_custom_command(OUTPUT ${EPC_PYTHON_PACKAGE_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/epc/${f}
      ${EPC_PYTHON_PACKAGE_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/epc/${f} VERBATIM)
  list(APPEND EPC_PYTHON_COPIED ${EPC_PYTHON_PACKAGE_DIR}/${f})
endforeach()
add_custom_target(epc_python_files ALL DEPENDS ${EPC_PYTHON_COPIED})
add_dependencies(epc_python epc_python_files)

# Debian's interpreter reads /usr/lib/python3/dist-packages (prefix /usr) and
# /usr/local/lib/python3.X/dist-packages (prefix /usr/local); elsewhere set PYTHONPATH.
set(EPC_PYTHON_INSTALL_DIR lib/python3/dist-packages CACHE STRING
  "Where the Python package epc is installed, relative to the prefix")
install(TARGETS epc_python LIBRARY DESTINATION ${EPC_PYTHON_INSTALL_DIR}/epc)
install(FILES ${EPC_PYTHON_COPIED} DESTINATION ${EPC_PYTHON_INSTALL_DIR}/epc)
