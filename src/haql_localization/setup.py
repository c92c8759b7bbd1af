"""ament_python package haql_localization."""

from setuptools import find_packages, setup

PACKAGE = "haql_localization"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # Package data (maps, URDF, ...) lives inside the python package and is listed here.
    package_data={PACKAGE: []},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="HAQL developers",
    maintainer_email="dev@haql.local",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "mcl = haql_localization.mcl_node:main",
            "haql-mcl-bench = haql_localization.bench:main",
        ],
    },
)
