from setuptools import find_packages, setup

PACKAGE = "dock_tools"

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
    description="The dock command line and its tools: demo, evaluation, campaigns, reports.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dock = dock_tools.cli:main",
        ],
    },
)
