# The Python package `daa` (nanobind): the extension daa._daa over the public C++ API, and
# the pure-Python modules beside it. The build tree gets a complete, importable package in
# ${CMAKE_BINARY_DIR}/python/daa (what ctest's pytest run imports); `pip install .` /
# `pip wheel .` (scikit-build-core, pyproject.toml) install component `python`: the package
# with libdaa.so next to the extension (RPATH $ORIGIN), so the wheel works outside the build.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(nanobind CONFIG REQUIRED HINTS ${DAA_NANOBIND_DIR})

set(DAA_PY_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/daa)
# NOMINSIZE: -O3 like the library (the strided-copy loop is here), not nanobind's -Os.
nanobind_add_module(daa_python NB_STATIC NOMINSIZE
  src/module.cpp
  src/errors.cpp
  src/arrays.cpp
  src/bind_context.cpp
  src/bind_detect.cpp
  src/bind_synth_io.cpp)
set_target_properties(daa_python PROPERTIES OUTPUT_NAME _daa LIBRARY_OUTPUT_DIRECTORY ${DAA_PY_PACKAGE_DIR}
                      INSTALL_RPATH "$ORIGIN")
target_link_libraries(daa_python PRIVATE ${DAA_LIBRARIES} daa_warnings)
# The pure-Python half, copied next to the extension at build time.
set(DAA_PY_FILES __init__.py __init__.pyi py.typed plot.py)
set(DAA_PY_COPIES)
foreach(f ${DAA_PY_FILES})
  add_custom_command(OUTPUT ${DAA_PY_PACKAGE_DIR}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/daa/${f} ${DAA_PY_PACKAGE_DIR}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/daa/${f})
  list(APPEND DAA_PY_COPIES ${DAA_PY_PACKAGE_DIR}/${f})
endforeach()
add_custom_target(daa_python_files ALL DEPENDS ${DAA_PY_COPIES})
add_dependencies(daa_python daa_python_files)

# Wheel contents (scikit-build-core installs component `python` only; wheel.install-dir is
# the site-packages root). Each library goes in under its soname (libdaa.so.MAJOR, ...), the
# name the extension asks for; a wheel holds no symlinks, so the real file gets that name.
install(TARGETS daa_python LIBRARY DESTINATION daa COMPONENT python EXCLUDE_FROM_ALL)
foreach(lib ${DAA_LIBRARIES})
  install(FILES $<TARGET_FILE:${lib}> DESTINATION daa RENAME $<TARGET_SONAME_FILE_NAME:${lib}> COMPONENT python
          EXCLUDE_FROM_ALL)
endforeach()
install(FILES ${DAA_PY_COPIES} DESTINATION daa COMPONENT python EXCLUDE_FROM_ALL)

if(DAA_BUILD_TESTS)
  # The pytest suite against the build tree's package (and so every backend built).
  add_test(NAME python.pytest COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
                                      ${CMAKE_SOURCE_DIR}/tests/python)
  set_tests_properties(python.pytest PROPERTIES TIMEOUT 900 ENVIRONMENT
                       "PYTHONPATH=${CMAKE_BINARY_DIR}/python;DAA_DATA_DIR=${CMAKE_SOURCE_DIR}/data")
endif()
