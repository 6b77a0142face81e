# volscope_bench: the engine of `volscope bench` (volscope-bench; scenes, renderer sweeps, timing through Google Benchmark, error
# against cached references, the VTK and VolPack peers, CSV/JSON/Markdown outputs).
find_package(benchmark CONFIG REQUIRED)
add_library(volscope_bench STATIC bench.cpp bench_levels.cpp bench_peers.cpp bench_report.cpp bench_scaling.cpp bench_scenes.cpp
  bench_sweeps.cpp)
target_link_libraries(volscope_bench PUBLIC volscope_render volscope_io PRIVATE benchmark::benchmark CLI11::CLI11)
# The VolPack peer is built beside shearwarp_bench when libvolpack1-dev is there (render/shearwarp/CMakeLists.txt).
if(TARGET volscope_volpack_peer)
  target_link_libraries(volscope_bench PRIVATE volscope_volpack_peer)
  target_compile_definitions(volscope_bench PRIVATE VOLSCOPE_HAVE_VOLPACK)
endif()
# volscope-bench: the benchmark's program, which `volscope bench` runs; beside volscope in the build tree.
add_executable(volscope-bench bench_main.cpp)
target_link_libraries(volscope-bench PRIVATE volscope_bench CLI11::CLI11)
set_target_properties(volscope-bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/src")
# The pre-integration table's build time, O(N^2) against the O(N^3) reference (bench/preintegration_bench.cpp).
add_executable(preintegration_bench "${PROJECT_SOURCE_DIR}/bench/preintegration_bench.cpp")
target_link_libraries(preintegration_bench PRIVATE volscope_core benchmark::benchmark)
