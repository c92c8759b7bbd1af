"""ament_python package haql_sim."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "haql_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # Package data (maps, URDF, ...) lives inside the python package and is listed here.
    package_data={PACKAGE: ["maps/*.yaml", "maps/*.pgm", "urdf/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="HAQL developers",
    maintainer_email="dev@haql.local",
    description=Path("package.xml").read_text().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "simulator = haql_sim.simulator_node:main",
            "teleop = haql_sim.teleop:main",
            "haql-sim-bench = haql_sim.bench:main",
        ],
    },
)
