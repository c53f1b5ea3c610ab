from setuptools import find_packages, setup

package_name = "heli_nodekit"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "heli_msgs_py"],
    package_data={package_name: ["*.xml"]},
    zip_safe=False,
    maintainer="heli_irlc maintainers",
    maintainer_email="heli-lab@example.org",
    description="What every node of the graph is made of: parameter specs, health and /diagnostics, the "
                "expected-publisher guard, peers' parameters, loop publishers and the intra-process bus, the "
                "node runner, DDS settings.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
