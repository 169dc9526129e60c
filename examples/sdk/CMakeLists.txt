# The SDK example built against an installed svo: cmake -S . -B b -DCMAKE_PREFIX_PATH=PREFIX
cmake_minimum_required(VERSION 3.16)
project(svo_example C)
set(CMAKE_C_STANDARD 11)
find_package(svo 0.1 REQUIRED)
add_executable(optical_depth optical_depth.c)
target_link_libraries(optical_depth PRIVATE svo::svo)
