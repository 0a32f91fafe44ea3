"""uuv_common: an ament_python ROS 2 package that is also an ordinary pip-installable package."""

from setuptools import find_packages, setup

package_name = "uuv_common"

setup(
    name=package_name,
    version="0.1.0",
    description="Shared pieces of the UUV SIL stack: model terms of eq. (4), frames, angles, integrators, config.",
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
        "numpy>=2",
        "pydantic>=2",
        "pyyaml>=6",
    ],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            # no command-line tools in this package
        ],
    },
)
