from setuptools import find_packages, setup

PACKAGE = "dock_foxglove"

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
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
    description="A Foxglove WebSocket bridge for the live ROS 2 graph (ros2msg schemas, CDR).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "foxglove_bridge = dock_foxglove.bridge_node:main",
        ],
    },
)
