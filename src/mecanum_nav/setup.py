"""Python package set-up for catkin (see catkin_python_setup in CMakeLists.txt)."""
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=['mecanum_nav', 'mecanum_nav.controller', 'mecanum_nav.offline',
                                          'mecanum_nav.navigation', 'mecanum_nav.planning',
                                          'mecanum_nav.ros'], package_dir={'': 'src'}))
