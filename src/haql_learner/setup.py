"""ament_python package haql_learner."""

from setuptools import find_packages, setup

PACKAGE = "haql_learner"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # Package data (maps, URDF, ...) lives inside the python package and is listed here.
    package_data={PACKAGE: ["maps/*.yaml", "maps/*.pgm"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", ["launch/robot_experiment.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="HAQL developers",
    maintainer_email="dev@haql.local",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "heuristic = haql_learner.nodes.heuristic_node:main",
            "scene = haql_learner.nodes.scene_node:main",
            "learner = haql_learner.nodes.learner_node:entry",
            "haql-launch = haql_learner.cli.launcher:main",
            "haql-robot = haql_learner.cli.driver:entry",
            "haql-analyze = haql_learner.cli.analysis:entry",
            "haql-main = haql_learner.cli.main_job:main",
            "haql-robot-bench = haql_learner.cli.bench:main",
            "haql-sweep = haql_learner.cli.sweep:entry",
        ],
    },
)
