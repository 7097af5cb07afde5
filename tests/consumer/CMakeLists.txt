# A minimal out-of-tree consumer of the installed epc package.
cmake_minimum_required(VERSION 3.16)
project(epc_consumer CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(epc CONFIG REQUIRED)
add_executable(epc_consumer main.cpp)
target_link_libraries(epc_consumer PRIVATE epc::runtime)
