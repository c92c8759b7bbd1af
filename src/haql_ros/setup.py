"""ament_python package haql_ros."""

from setuptools import find_packages, setup

PACKAGE = "haql_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["fastdds_profiles.xml"]},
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
            "recorder = haql_ros.recorder:main",
            "haql-ros2-run = haql_ros.run:main",
            "haql-bag-recover = haql_ros.bag_recover:main",
            "live = haql_ros.live:main",
        ],
    },
)
