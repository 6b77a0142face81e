include(GoogleTest)

# The reference ray caster against analytic answers (Beer-Lambert, Marschner-Lobb extremes, ramp means).
add_executable(reference_test reference_test.cpp)
target_link_libraries(reference_test PRIVATE volscope_render_reference GTest::gtest_main)
gtest_discover_tests(reference_test PROPERTIES LABELS cpu)

# The volume readers and the NRRD writer: hand-written files of every format, round trips, damaged input.
add_executable(io_test io_test.cpp)
target_link_libraries(io_test PRIVATE volscope_io ZLIB::ZLIB GTest::gtest_main)
gtest_discover_tests(io_test PROPERTIES LABELS cpu)
