from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dock_controller"

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
    # Parameter files (controller_node.yaml, generated from its parameter declarations).
    ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml"))),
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
    description=(
        "MR damper and clutch/brake control (controller_node) and PSO stiffness "
        "optimisation (optimizer_node)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = dock_controller.controller_node:main",
            "optimizer_node = dock_controller.optimizer_node:main",
        ],
    },
)
