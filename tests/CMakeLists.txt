include(GoogleTest)

# The reference ray caster against analytic answers (Beer-Lambert, Marschner-Lobb extremes, ramp means).
add_executable(reference_test reference_test.cpp)
target_link_libraries(reference_test PRIVATE volscope_render_reference GTest::gtest_main)
gtest_discover_tests(reference_test PROPERTIES LABELS cpu)
