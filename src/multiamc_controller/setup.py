from setuptools import find_packages, setup

package_name = "multiamc_controller"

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
    description="Mixing multicontroller node (and the AMC and APPC variants).",
    license="Apache-2.0",
    entry_points={"console_scripts": ["controller_node = multiamc_controller.controller_node:main"]},
)
