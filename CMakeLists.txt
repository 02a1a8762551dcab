# bwthumb — black-and-white "flat design" thumbnails of glTF 2.0 models.
# SPDX-License-Identifier: GPL-3.0-or-later
cmake_minimum_required(VERSION 3.25)
project(bwthumb VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(BWTHUMB_WERROR "Treat warnings as errors (CI)" OFF)
option(BWTHUMB_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BWTHUMB_BUILD_TESTS "Build the GoogleTest suite" ON)
option(BWTHUMB_BUILD_BENCH "Build the Google Benchmark suites" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Project-wide warnings; third-party headers are included as SYSTEM so they do not trip -Werror.
add_library(bwthumb_warnings INTERFACE)
target_compile_options(bwthumb_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor
                                                  -Wno-missing-field-initializers)
if(BWTHUMB_WERROR)
  target_compile_options(bwthumb_warnings INTERFACE -Werror)
endif()
if(BWTHUMB_SANITIZE)
  # GCC 12 reports false -Wmaybe-uninitialized inside libstdc++ (std::regex, std::function) when
  # ASan instrumentation is on; the normal build keeps the warning.
  target_compile_options(bwthumb_warnings INTERFACE -Wno-maybe-uninitialized)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# All dependencies are Debian packages (see scripts/install-deps.sh); nothing is vendored or downloaded.
find_package(Threads REQUIRED)
find_package(embree 3 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(draco REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_path(POTRACE_INCLUDE_DIR potracelib.h REQUIRED)
find_library(POTRACE_LIBRARY potrace REQUIRED)
add_library(bwthumb_potrace INTERFACE)
target_include_directories(bwthumb_potrace SYSTEM INTERFACE ${POTRACE_INCLUDE_DIR})
target_link_libraries(bwthumb_potrace INTERFACE ${POTRACE_LIBRARY})

add_subdirectory(engine)
add_subdirectory(api)
add_subdirectory(server)
add_subdirectory(cli)

if(BWTHUMB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
