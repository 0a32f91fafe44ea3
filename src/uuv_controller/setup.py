"""uuv_controller: an ament_python ROS 2 package that is also an ordinary pip-installable package."""

from setuptools import find_packages, setup

package_name = "uuv_controller"

setup(
    name=package_name,
    version="0.1.0",
    description="Trajectory-tracking controller: a pure-numpy core and its rclpy node.",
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
        "numpy>=2",
    ],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "uuv_controller_node = uuv_controller.node:main",
        ],
    },
)
