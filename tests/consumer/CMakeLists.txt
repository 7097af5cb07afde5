# A minimal out-of-tree consumer of the installed epc package: a check of the core
# runtime (epc::runtime only) and the onboard loop example (epc::runtime + epc::io).
cmake_minimum_required(VERSION 3.16)
project(epc_consumer CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(epc CONFIG REQUIRED)
add_executable(epc_consumer main.cpp)
target_link_libraries(epc_consumer PRIVATE epc::runtime)
if(EPC_EXAMPLES_DIR)
  add_executable(onboard_loop ${EPC_EXAMPLES_DIR}/onboard_loop.cpp)
  target_link_libraries(onboard_loop PRIVATE epc::runtime epc::io)
endif()
