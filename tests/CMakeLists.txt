include(GoogleTest)

# The reference ray caster against analytic answers (Beer-Lambert, Marschner-Lobb extremes, ramp means).
add_executable(reference_test reference_test.cpp)
target_link_libraries(reference_test PRIVATE volscope_render_reference GTest::gtest_main)
gtest_discover_tests(reference_test PROPERTIES LABELS cpu)

# The volume readers and the NRRD writer: hand-written files of every format, round trips, damaged input.
add_executable(io_test io_test.cpp)
target_link_libraries(io_test PRIVATE volscope_io ZLIB::ZLIB GTest::gtest_main)
gtest_discover_tests(io_test PROPERTIES LABELS cpu)

# The shared model: transfer functions, opacity correction, sampling, camera, metrics, generators.
add_executable(core_test core_test.cpp)
target_link_libraries(core_test PRIVATE volscope_core GTest::gtest_main)
gtest_discover_tests(core_test PROPERTIES LABELS cpu)

# Presets (volscope JSON, 3D Slicer presets.xml), sessions, images.
add_executable(scene_io_test scene_io_test.cpp)
target_link_libraries(scene_io_test PRIVATE volscope_io GTest::gtest_main)
gtest_discover_tests(scene_io_test PROPERTIES LABELS cpu)

# The command line end to end, bad input of every kind included.
add_test(NAME cli_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:volscope> ${VOLSCOPE_SOURCE_DIR})
set_tests_properties(cli_test PROPERTIES LABELS cpu)
