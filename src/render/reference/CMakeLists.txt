# volscope_render_reference: the double-precision CPU ray caster every other renderer is measured against.
add_library(volscope_render_reference STATIC
  reference_renderer.cpp
)
target_include_directories(volscope_render_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_link_libraries(volscope_render_reference PUBLIC volscope_core Threads::Threads)
