from setuptools import find_packages, setup

package_name = "multiamc_graph"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["fastdds.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="multiamc developers",
    maintainer_email="dev@multiamc.invalid",
    description="What the multiamc nodes share: the topic table, QoS, step placement, input guards, parameters.",
    license="Apache-2.0",
)
