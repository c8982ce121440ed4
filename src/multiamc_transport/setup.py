from setuptools import find_packages, setup

package_name = "multiamc_transport"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="multiamc",
    maintainer_email="multiamc@example.com",
    description="multiamc transport layer: rclpy or Cyclone DDS with ROS 2 wire conventions",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
