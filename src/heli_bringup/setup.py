from glob import glob

from setuptools import find_packages, setup

package_name = "heli_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the project's config/ (top level of the checkout), installed for runs without the checkout
        ("share/" + package_name + "/config", sorted(glob("../../config/*.yaml") + glob("../../config/*.json"))),
        # colcon: a hook (listed in colcon.pkg) that puts lib/heli_bringup, where heli lands, on PATH
        ("share/" + package_name + "/hook", ["hook/heli_path.dsv", "hook/heli_path.sh"]),
    ],
    install_requires=["setuptools", "numpy", "numba", "matplotlib", "PyYAML", "scipy", "websockets", "distributed",
                      "heli_msgs_py",
                      "heli_sim", "heli_control", "heli_driver", "heli_nodekit", "heli_bag", "heli_foxglove"],
    zip_safe=True,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="How the Aero 2 IRLC graph is started: the heli command, graph definitions, orchestrator, "
                "bench and bag tools.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heli = heli_bringup.cli:main",
        ],
    },
)
