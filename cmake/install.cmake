# `cmake --install`: the volscope program, volscope-bench (which `volscope bench` runs) in libexec, the bundled presets,
# and the libraries as a CMake package (cmake/volscopeConfig.cmake.in) with their headers under include/volscope, so
# that `#include "render/renderers.h"` reads the same inside the project and out.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The presets where the program looks for them (io/preset_io.h): PREFIX/share/volscope/presets, and the same path in
# the build tree.
file(GLOB VOLSCOPE_PRESET_FILES CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/tf_presets/*.json")
foreach(preset ${VOLSCOPE_PRESET_FILES})
  get_filename_component(name "${preset}" NAME)
  configure_file("${preset}" "${PROJECT_BINARY_DIR}/share/volscope/presets/${name}" COPYONLY)
endforeach()
install(FILES ${VOLSCOPE_PRESET_FILES} DESTINATION "${CMAKE_INSTALL_DATADIR}/volscope/presets")

install(TARGETS volscope RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
install(TARGETS volscope-bench RUNTIME DESTINATION "${CMAKE_INSTALL_LIBEXECDIR}/volscope")

# The libraries: each target's include root is src/ in the build tree and include/volscope once installed.
set(VOLSCOPE_PACKAGE_TARGETS volscope_core volscope_io volscope_render volscope_render_options volscope_render_reference
  volscope_render_shearwarp volscope_render_splat volscope_render_fourier volscope_render_gl volscope_glad)
foreach(target ${VOLSCOPE_PACKAGE_TARGETS})
  string(REPLACE "volscope_" "" exported "${target}")
  set_target_properties(${target} PROPERTIES EXPORT_NAME "${exported}")
endforeach()
foreach(target volscope_core volscope_io volscope_render volscope_render_options volscope_render_reference
        volscope_render_shearwarp volscope_render_splat volscope_render_fourier volscope_render_gl)
  set_property(TARGET ${target} PROPERTY INTERFACE_INCLUDE_DIRECTORIES
    "$<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>" "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/volscope>")
endforeach()
set_property(TARGET volscope_glad PROPERTY INTERFACE_INCLUDE_DIRECTORIES
  "$<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/third_party/glad/include>"
  "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/volscope>")
set_property(TARGET volscope_glad PROPERTY INTERFACE_SYSTEM_INCLUDE_DIRECTORIES
  "$<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/third_party/glad/include>")
install(TARGETS ${VOLSCOPE_PACKAGE_TARGETS} EXPORT volscopeTargets
  ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/src/core" "${PROJECT_SOURCE_DIR}/src/io" "${PROJECT_SOURCE_DIR}/src/render"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/volscope" FILES_MATCHING PATTERN "*.h")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/third_party/glad/include/"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/volscope" FILES_MATCHING PATTERN "*.h")
install(EXPORT volscopeTargets NAMESPACE volscope:: DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/volscope")
configure_package_config_file("${PROJECT_SOURCE_DIR}/cmake/volscopeConfig.cmake.in"
  "${PROJECT_BINARY_DIR}/volscopeConfig.cmake" INSTALL_DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/volscope")
write_basic_package_version_file("${PROJECT_BINARY_DIR}/volscopeConfigVersion.cmake" COMPATIBILITY SameMinorVersion)
install(FILES "${PROJECT_BINARY_DIR}/volscopeConfig.cmake" "${PROJECT_BINARY_DIR}/volscopeConfigVersion.cmake"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/volscope")
