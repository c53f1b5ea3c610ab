from setuptools import find_packages, setup

package_name = "heli_foxglove"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "foxglove-sdk", "heli_msgs_py", "heli_nodekit"],
    zip_safe=False,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="The live view: the graph on Foxglove's WebSocket protocol (heli_foxglove), with live parameters.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heli_foxglove = heli_foxglove.live_node:main",
        ],
    },
)
