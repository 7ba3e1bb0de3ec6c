from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dock_sim"

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
    # Parameter files; an empty list (no yaml yet) installs nothing and is fine.
    ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml"))),
    # The shipped robot descriptions (docs/mechanism.md): the paper's mechanism.
    ("share/" + PACKAGE + "/description", sorted(glob("description/*.urdf"))),
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="dock maintainers",
    maintainer_email="dock@example.com",
    description="Kane-model simulation of the bionic soft-docking mechanism and its sim_node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = dock_sim.sim_node:main",
        ],
    },
)
