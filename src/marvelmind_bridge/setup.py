"""Python package set-up for catkin (see catkin_python_setup in CMakeLists.txt)."""
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=['marvelmind_bridge', 'marvelmind_bridge.driver',
                                          'marvelmind_bridge.estimation', 'marvelmind_bridge.sim',
                                          'marvelmind_bridge.ros'], package_dir={'': 'src'}))
