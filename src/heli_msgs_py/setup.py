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
    install_requires=["setuptools", "numpy", "mcap", "PyYAML", "foxglove-sdk", "zstandard", "lz4"],
    package_data={package_name: ["*.xml"]},
    zip_safe=False,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="The graph's interface for the Aero 2 IRLC project: topic names, QoS, joint names, array layouts, bag schema helpers.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heli_recorder = heli_msgs_py.recorder_node:main",
            "heli_foxglove = heli_msgs_py.live_node:main",
        ],
    },
)
