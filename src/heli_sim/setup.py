from glob import glob

from setuptools import find_packages, setup

package_name = "heli_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/presets", sorted(glob("../../config/presets/*.yaml"))),  # heli_sim.presets
    ],
    install_requires=["setuptools", "numpy", "numba", "scipy", "PyYAML", "heli_msgs_py", "heli_nodekit"],
    zip_safe=True,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="Simulated 2-DOF helicopter (Quanser Aero 2 / paper model): pure dynamics and a thin rclpy node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heli_sim = heli_sim.sim_node:main",
        ],
    },
)
