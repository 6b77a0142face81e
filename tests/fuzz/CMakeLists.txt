# Fuzz targets, one per volume reader and one each for preset and session JSON (fuzz_support.h says what they
# accept). Two builds of the same sources:
# - always (with the tests): fuzz_replay_<target>, replay_main.cpp's driver, which CTest runs on corpus/<target>/
#   (the seeds and every input that ever crashed a target), in the normal and the sanitized build;
# - with VOLSCOPE_FUZZ=ON (clang; scripts/fuzz.sh): fuzz_<target>, linked with libFuzzer.
set(VOLSCOPE_VOLUME_FUZZ_TARGETS nrrd metaimage nifti inv3 dicom)
set(VOLSCOPE_FUZZ_INPUT_nrrd input.nrrd)
set(VOLSCOPE_FUZZ_INPUT_metaimage input.mha)
set(VOLSCOPE_FUZZ_INPUT_nifti input.nii)
set(VOLSCOPE_FUZZ_INPUT_inv3 input.inv3)
set(VOLSCOPE_FUZZ_INPUT_dicom input.dcm)

function(volscope_fuzz_target name source)
  set(corpus "${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}")
  foreach(kind IN ITEMS replay fuzz)
    if(kind STREQUAL "replay" AND NOT VOLSCOPE_BUILD_TESTS)
      continue()
    endif()
    if(kind STREQUAL "fuzz" AND NOT VOLSCOPE_FUZZ)
      continue()
    endif()
    set(target fuzz_${name})
    set(sources ${source})
    if(kind STREQUAL "replay")
      set(target fuzz_replay_${name})
      list(APPEND sources replay_main.cpp)
    endif()
    add_executable(${target} ${sources})
    target_link_libraries(${target} PRIVATE volscope_io)
    if(DEFINED VOLSCOPE_FUZZ_INPUT_${name})
      target_compile_definitions(${target} PRIVATE VOLSCOPE_FUZZ_INPUT="${VOLSCOPE_FUZZ_INPUT_${name}}")
    endif()
    if(kind STREQUAL "fuzz")
      target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    else()
      add_test(NAME fuzz_corpus_${name} COMMAND ${target} ${corpus})
      # Under the sanitizers, one allocation over 512 MiB fails the replay as -malloc_limit_mb=512 fails a fuzz run
      # (scripts/test.sh's ASAN_OPTIONS, with that limit added; other builds ignore the variable).
      set_tests_properties(fuzz_corpus_${name} PROPERTIES LABELS cpu ENVIRONMENT
        "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:intercept_tls_get_addr=0:max_allocation_size_mb=512")
    endif()
  endforeach()
endfunction()

foreach(name IN LISTS VOLSCOPE_VOLUME_FUZZ_TARGETS)
  volscope_fuzz_target(${name} volume_reader_fuzzer.cpp)
endforeach()
volscope_fuzz_target(preset preset_fuzzer.cpp)
volscope_fuzz_target(session session_fuzzer.cpp)
