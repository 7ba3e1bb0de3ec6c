from setuptools import find_packages, setup

PACKAGE = "dock_ros2cli"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="dock maintainers",
    maintainer_email="dock@example.com",
    description="The ros2 command of the pip install: a subset of ros2cli "
    "(python -m dock_ros2cli; upstream ros2cli where it is importable).",
    license="Apache-2.0",
)
