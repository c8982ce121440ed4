from contextlib import contextmanager

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

package_name = "multiamc_bag"

# setuptools' own console-script wrapper finds its entry point through the package's
# metadata (importlib.metadata), which is on the path only in a sourced workspace: run by
# its full path it dies with PackageNotFoundError. This wrapper imports the entry point
# directly, as pip's wrappers do, so `install/multiamc_bag/lib/multiamc_bag/recover_bag`
# works with or without `source install/setup.bash`, and `ros2 run` finds the same file.
DIRECT_WRAPPER = '''\
# {name}: console script of {package} ({module}:{attr}), written by its setup.py.
# It imports its entry point directly (no package-metadata lookup), so it runs by its
# full path without a sourced workspace, with any Python that can import {package}.
import sys

try:
    from {module} import {attr}
except ModuleNotFoundError as exc:
    sys.exit(f"{name}: cannot import {{exc.name}}; source the workspace's install/setup.bash "
             "or run it with the Python environment multiamc is installed in")

if __name__ == "__main__":
    sys.exit({attr}())
'''


def _direct_get_args(cls, dist, header=None):
    """ScriptWriter.get_args for console_scripts, with DIRECT_WRAPPER as the script."""
    if header is None:
        header = cls.get_header()
    for name, ep in dist.get_entry_map("console_scripts").items():
        cls._ensure_safe_name(name)
        text = DIRECT_WRAPPER.format(name=name, package=package_name, module=ep.module_name,
                                     attr=".".join(ep.attrs))
        yield from cls._get_script_args("console", name, header, text)


@contextmanager
def _direct_wrappers():
    from setuptools.command.easy_install import ScriptWriter
    original = ScriptWriter.__dict__["get_args"]
    ScriptWriter.get_args = classmethod(_direct_get_args)
    try:
        yield
    finally:
        ScriptWriter.get_args = original


class Develop(develop):  # colcon build --symlink-install
    def install_wrapper_scripts(self, dist):
        with _direct_wrappers():
            return super().install_wrapper_scripts(dist)


class InstallScripts(install_scripts):  # colcon build
    def _install_ep_scripts(self):
        with _direct_wrappers():
            return super()._install_ep_scripts()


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
    cmdclass={"develop": Develop, "install_scripts": InstallScripts},
    entry_points={"console_scripts": ["recover_bag = multiamc_bag.recover:main"]},
)
