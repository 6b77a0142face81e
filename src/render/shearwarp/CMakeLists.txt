# volscope_render_shearwarp: software shear-warp after Lacroute & Levoy (SIGGRAPH 1994). CPU only, no OpenGL.
add_library(volscope_render_shearwarp STATIC
  kernels/composite_avx2.cpp
  kernels/composite_sse2.cpp
  post_classified.cpp
  rle_volume.cpp
  shear_warp_factorization.cpp
  shear_warp_renderer.cpp
  value_projection.cpp
)
target_include_directories(volscope_render_shearwarp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_link_libraries(volscope_render_shearwarp PUBLIC volscope_core Threads::Threads)
