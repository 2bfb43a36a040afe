"""ament_python build description of reactive_stepping."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "reactive_stepping"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="reactive_stepping developers",
    maintainer_email="dev@reactive-stepping.invalid",
    description="Reactive stepping to prevent falling for humanoids (Morisawa et al.).",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "reactive-stepping = reactive_stepping.cli.main:main",
            "planner_node = reactive_stepping.ros.planner_node:main",
            "stabilizer_node = reactive_stepping.ros.stabilizer_node:main",
            "sim_bridge_node = sim_bridge.ros.bridge_node:main",
            "recorder_node = reactive_stepping.ros.recorder_node:main",
        ],
    },
)
