# volscope_render_gl: the OpenGL layer (contexts, RAII owners, textures and the resources the renderers share, render
# targets, programs, embedded shaders), the GLSL ray-marcher and the slicer.
# No libGL/libOpenGL/libEGL/libOSMesa at link time: libEGL.so.1 and libOSMesa.so.8 are opened at run time and every
# GL entry point is loaded through glad (see gl_context.h), so a machine without Mesa still runs the CPU renderers.

# glad 2, generated into third_party/glad (the command is in third_party/README.md); third-party C, built quietly.
set(VOLSCOPE_GLAD_DIR "${PROJECT_SOURCE_DIR}/third_party/glad")
add_library(volscope_glad STATIC "${VOLSCOPE_GLAD_DIR}/src/gl.c" "${VOLSCOPE_GLAD_DIR}/src/egl.c")
target_include_directories(volscope_glad SYSTEM PUBLIC "${VOLSCOPE_GLAD_DIR}/include")
target_compile_options(volscope_glad PRIVATE -w)
set_target_properties(volscope_glad PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(volscope_glad PUBLIC ${CMAKE_DL_LIBS})

# The shaders are embedded at build time, so that the binaries work anywhere (no path to the source tree).
file(GLOB VOLSCOPE_SHADER_FILES CONFIGURE_DEPENDS
  "${PROJECT_SOURCE_DIR}/shaders/*.glsl" "${PROJECT_SOURCE_DIR}/shaders/*.vert" "${PROJECT_SOURCE_DIR}/shaders/*.frag"
  "${PROJECT_SOURCE_DIR}/shaders/*.comp")
set(VOLSCOPE_EMBEDDED_SHADERS "${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp")
add_custom_command(
  OUTPUT "${VOLSCOPE_EMBEDDED_SHADERS}"
  COMMAND ${CMAKE_COMMAND} -DSHADER_DIR=${PROJECT_SOURCE_DIR}/shaders -DOUTPUT=${VOLSCOPE_EMBEDDED_SHADERS}
          -P "${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake"
  DEPENDS ${VOLSCOPE_SHADER_FILES} "${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake"
  COMMENT "Embedding shaders/ into embedded_shaders.cpp"
  VERBATIM)

add_library(volscope_render_gl STATIC
  brick_grid.cpp
  brick_pool.cpp
  filtering_probe.cpp
  gl_context.cpp
  gl_objects.cpp
  gl_textures.cpp
  light_sweep.cpp
  program_cache.cpp
  raymarch_renderer.cpp
  render_target.cpp
  slicing_renderer.cpp
  volume_resources.cpp
  volume_uniforms.cpp
  shader_library.cpp
  "${VOLSCOPE_EMBEDDED_SHADERS}"
)
target_include_directories(volscope_render_gl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_link_libraries(volscope_render_gl PUBLIC volscope_core volscope_glad PRIVATE ${CMAKE_DL_LIBS})


# volscope_gl_window: a GLFW window as a GlContext, for the viewer; kept apart so headless tools need no X libraries.
find_package(glfw3 CONFIG REQUIRED)
add_library(volscope_gl_window STATIC glfw_context.cpp)
target_link_libraries(volscope_gl_window PUBLIC volscope_render_gl PRIVATE glfw)
