from setuptools import find_packages, setup

package_name = "multiamc_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "PyYAML", "matplotlib", "rosbags", "mcap", "mcap-ros2-support",
                      "zstandard"],
    zip_safe=True,
    maintainer="multiamc developers",
    maintainer_email="dev@multiamc.invalid",
    description="rosbag2 (MCAP) recording, reading, recovery and figures of multiamc runs.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["recover_bag = multiamc_bag.recover:main"]},
)
