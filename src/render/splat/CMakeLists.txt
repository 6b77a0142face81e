# volscope_render_splat: splatting after Westover (SIGGRAPH 1990) with image-aligned sheet buffers (Mueller &
# Crawfis 1998) and post-classification. CPU only, no OpenGL.
add_library(volscope_render_splat STATIC
  splat_renderer.cpp
)
target_include_directories(volscope_render_splat PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_link_libraries(volscope_render_splat PUBLIC volscope_core Threads::Threads)
