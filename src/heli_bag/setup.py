from setuptools import find_packages, setup

package_name = "heli_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "mcap", "PyYAML", "zstandard", "lz4", "heli_msgs_py", "heli_nodekit"],
    zip_safe=False,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="rosbag2 (Jazzy) compatible MCAP bags: the format, the chunked writer, recover, the recorder "
                "node (heli_recorder) and the player.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heli_recorder = heli_bag.recorder_node:main",
        ],
    },
)
