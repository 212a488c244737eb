# The installed package works for a downstream project: install to a scratch prefix, then
# configure and build tests/consumer against it with find_package(endoscale).
# With the Python package: Debian's python3 imports the installed copy, and the default install
# folder under the configured prefix is on its path.
set(python_install_args)
if(ENDOSCALE_BUILD_PYTHON)
  set(python_install_args -DPYTHON3=${ENDOSCALE_PYTHON3} -DPYTHON_DIR=${ENDOSCALE_PYTHON_INSTALL_DIR}
                          -DINSTALL_PREFIX=${CMAKE_INSTALL_PREFIX})
endif()
if(TARGET endoscale_node)
  list(APPEND python_install_args -DROSLAUNCH=roslaunch)
endif()
add_test(NAME install_consumer
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
    ${python_install_args}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer.cmake)
set_tests_properties(install_consumer PROPERTIES TIMEOUT 600)

# The README's results tables are the committed ones (results/, made by scripts/make_results.sh).
add_test(NAME readme_quotes_results
         COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/readme_results.py ${PROJECT_SOURCE_DIR})
set_tests_properties(readme_quotes_results PROPERTIES
                     PASS_REGULAR_EXPRESSION "readme-results: the README quotes")

# One folder, one target, one include path; headers include only what their target depends on;
# docs/DESIGN.md's module graph is CMake's.
add_test(NAME module_graph
         COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/module_graph.py ${PROJECT_SOURCE_DIR})
set_tests_properties(module_graph PROPERTIES PASS_REGULAR_EXPRESSION "module-graph: [0-9]+ targets")
add_test(NAME option_flags
         COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/option_flags.py ${PROJECT_SOURCE_DIR})
set_tests_properties(option_flags PROPERTIES PASS_REGULAR_EXPRESSION "option-flags: [0-9]+ fields")

# `run` under faults (tests/run_faults.py): killed at random moments and resumed (the outputs
# are an uninterrupted run's), and a disk that fills up (a clear stop, the finished frames kept).
add_test(NAME run_killed_and_resumed
         COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/run_faults.py kill
                 $<TARGET_FILE:endoscale> ${CMAKE_CURRENT_BINARY_DIR}/faults_kill)
add_test(NAME run_disk_full
         COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/run_faults.py disk-full
                 $<TARGET_FILE:endoscale> ${CMAKE_CURRENT_BINARY_DIR}/faults_disk_full)
set_tests_properties(run_killed_and_resumed run_disk_full PROPERTIES TIMEOUT 600
                     SKIP_RETURN_CODE 77)

# scripts/paired_depth_difference.py (two models' depth compared frame by frame) on folders with
# known errors.
add_test(NAME paired_depth_difference
         COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/paired_depth_difference_test.py
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/paired_depth_difference)
set_tests_properties(paired_depth_difference PROPERTIES
                     PASS_REGULAR_EXPRESSION "paired-depth-difference ok")
