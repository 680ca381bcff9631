# CMake conventions shared by the packages of the Mecanum MPC-DCBF workspace, registered with
# catkin_package(CFG_EXTRAS ...) by mecanum_common: a package that lists mecanum_common in
# find_package(catkin REQUIRED COMPONENTS mecanum_common ...) gets these macros.
#
#   mecanum_install_programs(nodes/a nodes/b scripts/c)
#       devel-space wrappers and install rules for the package's Python executables, named
#       explicitly. A file in nodes/ or scripts/ that is not listed stops the configuration
#       with its name: a new executable cannot silently lack its wrapper.
#   mecanum_install_share(config launch ...)
#       install the listed package folders to share/<package>/.
#   mecanum_add_tests()
#       with CATKIN_ENABLE_TESTING, register the package's tests with catkin: one pytest run of
#       test/ (unit tests, JUnit XML to test_results/<package>/pytest-test.xml) and one rostest
#       per test/*.test, so `catkin_make run_tests` (or run_tests_<package>) runs them.

function(mecanum_install_programs)
  file(GLOB _present RELATIVE ${PROJECT_SOURCE_DIR} CONFIGURE_DEPENDS
    ${PROJECT_SOURCE_DIR}/nodes/* ${PROJECT_SOURCE_DIR}/scripts/*)
  list(FILTER _present EXCLUDE REGEX "(\\.pyc|__pycache__|\\.md)$")
  foreach(_program ${_present})
    if(NOT _program IN_LIST ARGN)
      message(FATAL_ERROR "${PROJECT_NAME}: ${_program} is not listed in "
        "mecanum_install_programs() of ${PROJECT_SOURCE_DIR}/CMakeLists.txt: add it there "
        "(executables are named explicitly).")
    endif()
  endforeach()
  foreach(_program ${ARGN})
    if(NOT EXISTS ${PROJECT_SOURCE_DIR}/${_program})
      message(FATAL_ERROR "${PROJECT_NAME}: mecanum_install_programs() lists ${_program}, "
        "which does not exist")
    endif()
  endforeach()
  catkin_install_python(PROGRAMS ${ARGN} DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endfunction()

macro(mecanum_install_share)
  foreach(_mecanum_dir ${ARGN})
    install(DIRECTORY ${_mecanum_dir} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  endforeach()
endmacro()

function(mecanum_add_pytest path)
  # The workspace's conftest.py turns *.test files into pytest items; here rostest runs them
  # (add_rostest), so pytest only collects the unit tests.
  set(_name ${path})
  string(REPLACE "/" "." _name ${_name})
  set(_results ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME})
  set(_xml pytest-${_name}.xml)
  catkin_run_tests_target("pytest" ${_name} ${_xml}
    COMMAND "${CMAKE_COMMAND} -E make_directory ${_results}"
            "${PYTHON_EXECUTABLE} -m pytest ${PROJECT_SOURCE_DIR}/${path} --ignore-glob=*.test -p no:cacheprovider --junitxml=${_results}/${_xml}"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endfunction()

macro(mecanum_add_tests)
  if(CATKIN_ENABLE_TESTING AND EXISTS ${PROJECT_SOURCE_DIR}/test)
    file(GLOB _mecanum_unit_tests RELATIVE ${PROJECT_SOURCE_DIR} CONFIGURE_DEPENDS
      ${PROJECT_SOURCE_DIR}/test/test_*.py)
    if(_mecanum_unit_tests)
      mecanum_add_pytest(test)
    endif()
    file(GLOB _mecanum_rostests RELATIVE ${PROJECT_SOURCE_DIR} CONFIGURE_DEPENDS
      ${PROJECT_SOURCE_DIR}/test/*.test)
    if(_mecanum_rostests)
      find_package(rostest REQUIRED)
    endif()
    foreach(_mecanum_rostest ${_mecanum_rostests})
      add_rostest(${_mecanum_rostest})
    endforeach()
  endif()
endmacro()
