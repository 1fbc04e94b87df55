import os
import sys
from glob import glob

from setuptools import find_packages, setup

package_name = "underact2r_ros"

# ROS 2 Python packages come from the ROS install (apt/colcon) or from the
# `ros` extra; they are never install_requires, because on a colcon-built
# machine pip cannot see them and the console scripts would refuse to start.
ROS_WHEELS = [
    "ros-jazzy-rclpy[fastrtps]",
    "ros-jazzy-sensor-msgs",
    "ros-jazzy-std-msgs",
    "ros-jazzy-geometry-msgs",
    "ros-jazzy-nav-msgs",
    "ros-jazzy-std-srvs",
    "ros-jazzy-diagnostic-msgs",
    "ros-jazzy-visualization-msgs",
]


def compiled_extensions():
    """The core, control and planning layers as mypyc C extensions, when UNDERACT2R_COMPILE=1 (docs/speed.md).

    The same typed sources are compiled, so results are identical; without the variable (or without mypy and a C
    compiler) the package is plain Python. underact2r_ros/compiled.py names the layers and reports what runs.
    """
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "underact2r_ros"))
    try:
        import compiled  # the package's own list of what is compiled, as a plain module (no package import)
    finally:
        sys.path.pop(0)
    if os.environ.get(compiled.COMPILE_ENV, "") != "1":
        return []
    from mypyc.build import mypycify  # needs mypy in the build environment: pip install --no-build-isolation

    sources = [os.path.join("underact2r_ros", rel) for rel in compiled.compiled_sources("underact2r_ros")]
    # The stamp lets the package notice extensions built from other sources (compiled.py) and run the sources.
    with open(os.path.join("underact2r_ros", compiled.SOURCES_STAMP), "w") as f:
        f.write(compiled.sources_digest("underact2r_ros"))
    return mypycify(["--config-file", "mypy.ini"] + sources, opt_level=os.environ.get("MYPYC_OPT_LEVEL", "3"),
                    group_name="underact2r_ros.inner_loop")


setup(
    name=package_name,
    ext_modules=compiled_extensions(),
    version="0.1.0",
    packages=find_packages(exclude=["test", "benchmarks"]),
    package_data={package_name: ["compiled_sources.sha256"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.rviz")),
    ],
    python_requires=">=3.10",
    install_requires=["numpy", "scipy", "pyyaml"],
    extras_require={
        # rosbags writes and reads rosbag2 (MCAP, sqlite3) without a ROS install; mcap + mcap-ros2-support is an
        # independent reader the tests check simulate --bag's files with.
        # pytest-xdist: README's test command runs the suite on two workers (CI's two cores).
        "test": ["pytest", "pytest-xdist>=3.5", "dask[distributed]", "rosbags>=0.10", "mcap>=1.1",
                 "mcap-ros2-support>=0.5"],
        "bag": ["rosbags>=0.10"],
        "plot": ["matplotlib"],
        "ros": ROS_WHEELS,
        "bench": ["matplotlib", "mujoco"],
        "lint": ["ruff", "mypy"],
        "dev": ["pytest", "ruff", "mypy", "matplotlib"],
        "study": ["dask[distributed]"],
    },
    zip_safe=True,
    maintainer="underact2r_ros maintainers",
    maintainer_email="maintainers@underact2r.invalid",
    description="Two-stage point-to-point control of a 2R arm with a passive, friction-braked elbow",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "simulate = underact2r_ros.cli.simulate:main",
            "plant_sim = underact2r_ros.ros.entry:plant_sim",
            "controller = underact2r_ros.ros.entry:controller",
            "bringup = underact2r_ros.ros.entry:bringup",
            "identify = underact2r_ros.cli.identify:main",
            "underact2r_study = underact2r_ros.study.cli:main",
        ],
    },
)
