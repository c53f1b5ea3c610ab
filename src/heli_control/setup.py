from setuptools import find_packages, setup

package_name = "heli_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "numba", "matplotlib", "heli_msgs_py", "heli_sim", "heli_nodekit"],
    zip_safe=True,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="IRLC controller (critic and actor RBF networks, IBLF), hysteresis quantizer, baselines, and "
                "their thin rclpy nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heli_controller = heli_control.controller_node:main",
            "heli_quantizer = heli_control.quantizer_node:main",
            "heli_composed = heli_bringup.composed.sim:main",
        ],
    },
)
