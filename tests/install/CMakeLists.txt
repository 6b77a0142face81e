# A program outside the project that uses the installed package, as any other would (tests/install_test.sh).
cmake_minimum_required(VERSION 3.25)
project(volscope_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(volscope 0.1 CONFIG REQUIRED)
add_executable(render_box render_box.cpp)
target_link_libraries(render_box PRIVATE volscope::render volscope::io)
