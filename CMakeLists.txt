cmake_minimum_required(VERSION 3.25)
project(svo VERSION 0.1.0 LANGUAGES C CXX)
# The one place the version lives: every tool's --version and the files they write say it.
add_compile_definitions(SVO_VERSION="${PROJECT_VERSION}")

# C11 everywhere; C++ (17, what OpenVDB 10 needs) only inside the OpenVDB bridge.
set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SVO_WERROR "Treat warnings as errors (on in CI)" OFF)
option(SVO_WITH_VDB "Build the OpenVDB bridge (formats/vdb)" ON)
option(SVO_WITH_VIEWER "Build svo-view (runtime/)" ON)
option(SVO_WITH_PEERS "Build the NanoVDB benchmark peers when libnanovdb-dev is installed" ON)
option(SVO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

add_compile_options(-Wall -Wextra)
if(SVO_WERROR)
  add_compile_options(-Werror)
endif()
if(SVO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Third-party header code exempted, narrowly and with the proof: tests/sanitize/.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/tests/sanitize/ubsan-ignorelist.txt>)
  endif()
endif()
# POSIX (mkstemp, fsync, getopt_long, clock_gettime) with -std=c11.
add_compile_definitions(_POSIX_C_SOURCE=200809L _DEFAULT_SOURCE)

set(THREADS_PREFER_PTHREAD_FLAG ON)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)

# Every tool lands in build/bin, where tests and scripts find it.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

enable_testing()

# Rooms in the order data flows (docs/ARCHITECTURE.md): each depends only on those before.
add_subdirectory(formats)
if(SVO_WITH_VIEWER)
  add_subdirectory(runtime)
endif()
add_subdirectory(tools)
add_subdirectory(tests)
