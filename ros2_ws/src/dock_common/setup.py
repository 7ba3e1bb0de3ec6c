from setuptools import find_packages, setup

PACKAGE = "dock_common"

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
    description="The dock suite's shared layer: names, units, the paper's tables, the "
    "declarative parameter engine, the node entry point, stamps and process groups.",
    license="Apache-2.0",
)
