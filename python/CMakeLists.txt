# The Python module `cannula` (docs/python.md): the extension _cannula over
# the library, and the package around it, laid out in the build folder as
# installed (build/python/cannula/), so PYTHONPATH=build/python imports it.
pybind11_add_module(_cannula MODULE cannula/_cannula.cpp)
target_link_libraries(_cannula PRIVATE cannula_evaluation)
target_compile_options(_cannula PRIVATE ${CANNULA_WARNINGS})
set(CANNULA_PYTHON_PACKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/cannula)
set_target_properties(_cannula PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CANNULA_PYTHON_PACKAGE_DIR})
configure_file(cannula/__init__.py ${CANNULA_PYTHON_PACKAGE_DIR}/__init__.py COPYONLY)

# Installed beside the interpreter's other packages under the prefix:
# PREFIX/lib/python3.X/dist-packages on Debian (in sys.path for
# PREFIX=/usr/local), site-packages elsewhere.
get_filename_component(_cannula_site ${Python_SITEARCH} NAME)
set(CANNULA_PYTHON_INSTALL_DIR
    lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/${_cannula_site}
    CACHE STRING "Where the Python package is installed, relative to the prefix")
install(TARGETS _cannula LIBRARY DESTINATION ${CANNULA_PYTHON_INSTALL_DIR}/cannula)
install(FILES cannula/__init__.py DESTINATION ${CANNULA_PYTHON_INSTALL_DIR}/cannula)

if(CANNULA_BUILD_TESTS)
  # pytest (python3-pytest) over python/tests, with the built package and the
  # built command line (the module must plan as `cannula plan` does).
  add_test(NAME python_module
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_module PROPERTIES
    ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};CANNULA_EXE=$<TARGET_FILE:cannula>;CANNULA_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    TIMEOUT 900)
endif()
