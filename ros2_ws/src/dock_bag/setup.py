from setuptools import find_packages, setup

PACKAGE = "dock_bag"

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
    description="rosbag2 (MCAP) bags in pure Python: schemas, writer, reader, repair; "
    "the recorder and player nodes beside them.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder_node = dock_bag.recorder_node:main",
            "player_node = dock_bag.player:main",
        ],
    },
)
