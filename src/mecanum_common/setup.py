"""Python package set-up for catkin (see catkin_python_setup in CMakeLists.txt)."""
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=['mecanum_common', 'mecanum_common.ros'],
                                 package_dir={'': 'src'}))
