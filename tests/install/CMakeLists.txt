# A project outside the suite that uses the installed package (tests/install/check.cmake).
cmake_minimum_required(VERSION 3.25)
project(avd_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(avd CONFIG REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE avd::eval)
