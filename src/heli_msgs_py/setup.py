from setuptools import find_packages, setup

package_name = "heli_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "PyYAML"],
    zip_safe=False,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="The graph's message contract for the Aero 2 IRLC project: topic names, types, QoS, joint names, "
                "array layouts, stamps, ros2msg schema text.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
