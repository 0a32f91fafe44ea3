"""uuv_sim: an ament_python ROS 2 package that is also an ordinary pip-installable package."""

from setuptools import find_packages, setup

package_name = "uuv_sim"

setup(
    name=package_name,
    version="0.1.0",
    description="Offline closed-loop runner, rosbag2 (MCAP) tools and the uuv-sim / uuv-bag command lines.",
    maintainer="UUV SIL developers",
    maintainer_email="dev@example.com",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=[
        "uuv_common",
        "uuv_plant",
        "uuv_observer",
        "uuv_controller",
        "uuv_reference",
        "numpy>=2",
        "pyyaml>=6",
        "rosbags>=0.10",
        "matplotlib>=3.8",
        "tqdm>=4.60",
        "distributed>=2024.1",
        "pydantic>=2",
    ],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "uuv-sim = uuv_sim.cli:sim_main",
            "uuv-bag = uuv_sim.cli:bag_main",
            "uuv_recorder = uuv_sim.recorder:main",
        ],
    },
)
