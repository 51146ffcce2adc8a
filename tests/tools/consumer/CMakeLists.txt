# A tiny external project using the installed evortho package.
cmake_minimum_required(VERSION 3.18)
project(evortho_consumer CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(evortho REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE evortho::evortho)
