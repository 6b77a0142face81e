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

# The benchmark against the reference and, when VolPack is found, the VolPack peer (bench/).
if(TARGET volscope_io)
  add_subdirectory(${VOLSCOPE_SOURCE_DIR}/bench/volpack ${CMAKE_BINARY_DIR}/bench/volpack)
  add_executable(shearwarp_bench ${VOLSCOPE_SOURCE_DIR}/bench/shearwarp_bench.cpp)
  target_link_libraries(shearwarp_bench PRIVATE volscope_render_shearwarp volscope_render_reference volscope_io)
  target_include_directories(shearwarp_bench PRIVATE ${VOLSCOPE_SOURCE_DIR}/bench)
  # The same scene without OpenImageIO, for callgrind (bench/shearwarp_profile.cpp says why).
  add_executable(shearwarp_profile ${VOLSCOPE_SOURCE_DIR}/bench/shearwarp_profile.cpp)
  target_include_directories(shearwarp_profile PRIVATE ${VOLSCOPE_SOURCE_DIR}/bench)
  target_link_libraries(shearwarp_profile PRIVATE volscope_render_shearwarp)
  # Latencies at clinical size: first frame, TF edit, camera moves (bench/shearwarp_scale.cpp).
  add_executable(shearwarp_scale ${VOLSCOPE_SOURCE_DIR}/bench/shearwarp_scale.cpp)
  target_link_libraries(shearwarp_scale PRIVATE volscope_render_shearwarp volscope_io)
  if(TARGET volscope_volpack_peer)
    foreach(program shearwarp_bench shearwarp_profile)
      target_link_libraries(${program} PRIVATE volscope_volpack_peer)
      target_compile_definitions(${program} PRIVATE VOLSCOPE_HAVE_VOLPACK)
    endforeach()
  endif()
endif()
