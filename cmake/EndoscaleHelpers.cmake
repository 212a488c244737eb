# endoscale_library(NAME <name> SRCS ... DEPS ...)
#   Declares library target endoscale_<name> (alias endoscale::<name>), installed and exported.
#   Its headers are installed under include/endoscale/<name>/.
function(endoscale_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;HDRS;DEPS;PRIVATE_DEPS" ${ARGN})
  set(target endoscale_${ARG_NAME})
  add_library(${target} ${ARG_SRCS})
  add_library(endoscale::${ARG_NAME} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${ARG_NAME} OUTPUT_NAME endoscale_${ARG_NAME})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  install(TARGETS ${target} EXPORT endoscaleTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(FILES ${ARG_HDRS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/endoscale/${ARG_NAME})
endfunction()

# endoscale_test(NAME <name> SRCS ... DEPS ... [FIXTURE <ctest fixture>] [DEFINITIONS NAME="value" ...])
#   A GoogleTest executable next to the code it tests, registered with CTest; FIXTURE names a
#   CTest fixture (a set-up test, e.g. one generating reference data with python3-torch) that
#   runs first.
function(endoscale_test)
  if(NOT ENDOSCALE_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME;FIXTURE" "SRCS;DEPS;DEFINITIONS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_options(${ARG_NAME} PRIVATE -Wall -Wextra)
  target_compile_definitions(${ARG_NAME} PRIVATE ${ARG_DEFINITIONS})
  set(fixture_props)
  if(ARG_FIXTURE)
    set(fixture_props FIXTURES_REQUIRED ${ARG_FIXTURE})
  endif()
  gtest_discover_tests(${ARG_NAME} DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "ENDOSCALE_SOURCE_DIR=${PROJECT_SOURCE_DIR}" LABELS unit
                                  ${fixture_props})
endfunction()
