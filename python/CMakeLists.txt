# The `endoscale` Python package: the compiled module endoscale/_endoscale (pybind11) and the
# package's Python files, laid out in <build>/python/endoscale so that
#   PYTHONPATH=<build>/python python3 -c "import endoscale"
# works after the build, and installed where Debian's python3 finds it under the prefix.
# The interpreter is Debian's (ENDOSCALE_PYTHON3, /usr/bin/python3): its numpy, torch and cv2
# are the packages the tests use.
set(PYBIND11_FINDPYTHON ON)
set(Python_EXECUTABLE ${ENDOSCALE_PYTHON3})
find_package(pybind11 2.6 CONFIG)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "pybind11 was not found (Debian: pybind11-dev, python3-dev): run "
                      "scripts/install-deps.sh, or configure with -DENDOSCALE_BUILD_PYTHON=OFF")
endif()

set(package_dir ${PROJECT_BINARY_DIR}/python/endoscale)
# NO_EXTRAS: no link-time optimisation (the module is a thin layer; LTO only slows the build).
pybind11_add_module(endoscale_python MODULE NO_EXTRAS module.cc arrays.cc)
set_target_properties(endoscale_python PROPERTIES OUTPUT_NAME _endoscale
                      LIBRARY_OUTPUT_DIRECTORY ${package_dir})
target_link_libraries(endoscale_python PRIVATE endoscale::run endoscale::metrics endoscale::io
                      endoscale::pose endoscale::record endoscale::core opencv_imgproc)
target_compile_options(endoscale_python PRIVATE -Wall -Wextra)

set(package_files __init__.py _endoscale.pyi py.typed)
foreach(f ${package_files})
  configure_file(endoscale/${f} ${package_dir}/${f} COPYONLY)
endforeach()

# Debian's python3 looks in <prefix>/lib/python3/dist-packages for /usr, and in
# <prefix>/lib/python3.X/dist-packages for /usr/local (its site.py); elsewhere give PYTHONPATH.
execute_process(COMMAND ${ENDOSCALE_PYTHON3} -c
                        "import sys; print(f'{sys.version_info[0]}.{sys.version_info[1]}')"
                OUTPUT_VARIABLE python_version OUTPUT_STRIP_TRAILING_WHITESPACE)
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(default_python_dir lib/python3/dist-packages)
else()
  set(default_python_dir lib/python${python_version}/dist-packages)
endif()
set(ENDOSCALE_PYTHON_INSTALL_DIR ${default_python_dir} CACHE STRING
    "where the endoscale Python package is installed, relative to the prefix")
install(TARGETS endoscale_python LIBRARY DESTINATION ${ENDOSCALE_PYTHON_INSTALL_DIR}/endoscale)
install(FILES ${package_dir}/__init__.py ${package_dir}/_endoscale.pyi ${package_dir}/py.typed
        DESTINATION ${ENDOSCALE_PYTHON_INSTALL_DIR}/endoscale)

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME python_tests
           COMMAND ${ENDOSCALE_PYTHON3} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;ENDOSCALE_BINARY=$<TARGET_FILE:endoscale>;ENDOSCALE_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    TIMEOUT 600)
endif()
