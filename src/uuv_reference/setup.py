"""uuv_reference: an ament_python ROS 2 package that is also an ordinary pip-installable package."""

from setuptools import find_packages, setup

package_name = "uuv_reference"

setup(
    name=package_name,
    version="0.1.0",
    description="Reference trajectory (p_R, theta_R, psi_R, u_R, q_R, r_R): a pure-numpy core and its rclpy node.",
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
            "uuv_reference_node = uuv_reference.node:main",
        ],
    },
)
