from setuptools import find_packages, setup

package_name = "multiamc_supervisor"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="multiamc developers",
    maintainer_email="dev@multiamc.invalid",
    description="Multi-AMC supervisor node: parallel estimators, hysteresis switching and the mixer.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["supervisor_node = multiamc_supervisor.supervisor_node:main"]},
)
