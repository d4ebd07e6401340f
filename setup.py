"""ament_python / setuptools packaging for muscle_ros.

Versions are pinned in requirements.txt (the virtual-environment path); a
colcon build on a ROS 2 Jazzy install takes its dependencies from package.xml.
"""
from glob import glob

from setuptools import find_packages, setup

package_name = "muscle_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml", "LICENSE", "README.md"]),
        ("share/" + package_name + "/config",
         sorted(glob("config/*.yaml") + glob("config/*.xml") + glob("config/*.json"))),
        ("share/" + package_name + "/config/maps", sorted(glob("config/maps/*.yaml"))),
        ("share/" + package_name + "/launch", sorted(glob("launch/*.py"))),
        ("share/" + package_name + "/rviz", sorted(glob("rviz/*.rviz"))),
    ],
    install_requires=["setuptools", "rosbags"],
    # What colcon's Python test step looks for: with pytest among the test
    # dependencies `colcon test` runs `python -m pytest` (test/ from setup.cfg);
    # without it, unittest, which finds no test here. Both spellings, as Jazzy's
    # ament_python template and newer setuptools read them.
    tests_require=["pytest"],
    # bvhio (no rosdep key) only for the BVH commands: an extra, so the node's entry
    # points never require it.
    # "peers": optional packages that only the comparison scripts import (the OpenSim
    # importer is compared against OpenSim itself by muscle_ros/bench/osim_compare.py, the
    # bundled scene's MyoArm muscles against MuJoCo's MyoArm by
    # muscle_ros/bench/myoarm_compare.py); nothing else needs them, and there is no rosdep
    # key for them.
    extras_require={"test": ["pytest"], "mocap": ["bvhio==1.5.4"],
                    "peers": ["opensim==4.6", "mujoco==3.17.0", "myo-sim==0.2.4"]},
    zip_safe=True,
    maintainer="muscle_ros maintainers",
    maintainer_email="maintainers@muscle-ros.org",
    description="Real-time muscle deformation node for ROS 2 Jazzy",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "muscle_node = muscle_ros.ros.node:main",
            "muscle-ros = muscle_ros.cli:main",
        ],
    },
)
