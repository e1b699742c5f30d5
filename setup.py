# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
from glob import glob

from setuptools import find_packages, setup

package_name = "orni_aero"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    # The validation's data: the measured wing of Yeo et al. (2011, MIT licence,
    # with its README) and the stored UVLM results.
    package_data={package_name + ".validation": ["data/*.json", "data/yeo2011/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config",
         glob("config/*.yaml") + glob("config/*.json") + glob("config/*.xml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="orni_aero developers",
    maintainer_email="orni-aero@users.noreply.example",
    description="Onboard flapping-wing aerodynamics (Modified Strip Theory) for ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "orni-aero = orni_aero.__main__:main",
            "aero_node = orni_aero.nodes.executables:aero_node",
            "optimizer_node = orni_aero.nodes.executables:optimizer_node",
            "mavlink_bridge = orni_aero.nodes.executables:mavlink_bridge",
        ],
    },
)
