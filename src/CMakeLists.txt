# volscope_core: volume, gradients, histograms, transfer functions, camera, images, metrics. No OpenGL.
add_library(volscope_core STATIC
  core/error.cpp
  core/volume.cpp
)
target_include_directories(volscope_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(volscope_core PUBLIC glm::glm Threads::Threads)
target_compile_definitions(volscope_core PUBLIC GLM_FORCE_XYZW_ONLY
  VOLSCOPE_SOURCE_DIR="${VOLSCOPE_SOURCE_DIR}")
