cmake_minimum_required(VERSION 3.25)
# Build folders live beside the sources (build/, build-asan/): an in-source build would mix
# CMake's files into the tree.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are refused: remove CMakeCache.txt and CMakeFiles/ here, "
                      "then run: cmake -S . -B build -G Ninja")
endif()
project(fbdepth VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Flash-to-bang depth (FBDepth): AVD dataset and evaluation suite")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(AVD_WERROR "Treat compiler warnings as errors" ON)
option(AVD_BUILD_TESTS "Build the tests" ON)
# The benchmarks (bench/) time the optimised build; no test runs them, so the sanitizer and fuzz
# builds leave them out (scripts/test.sh --sanitize, scripts/fuzz.sh).
option(AVD_BUILD_BENCH "Build the benchmark tools of bench/" ON)
# AVD_SANITIZE: empty/OFF, or the sanitizers for -fsanitize= ("address,undefined", the CI's
# scripts/test.sh --sanitize; ON means the same).
set(AVD_SANITIZE "" CACHE STRING "Sanitizers for the whole build, e.g. address,undefined (ON = address,undefined)")
option(AVD_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only, scripts/fuzz.sh)" OFF)

include(cmake/avd.cmake)

# --- third-party (all Debian 12 packages, see scripts/install-deps.sh) -------------------------
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET
                  libavformat>=59 libavcodec>=59 libavutil>=57 libswscale>=6 libswresample>=4)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5-serial)
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs video dnn)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_path(VALIJSON_INCLUDE_DIR valijson/validator.hpp REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)

add_subdirectory(libavd)
avd_sanitizer_source_quirks()
add_subdirectory(tools)
if(AVD_BUILD_BENCH)
  add_subdirectory(bench)
endif()
avd_install_package()

if(AVD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
