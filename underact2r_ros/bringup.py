"""bringup: plant_sim and controller in one process (one executor), no launch file needed.

    ros2 run underact2r_ros bringup --ros-args --params-file config/params.yaml
"""

from __future__ import annotations

import sys

from .controller_node import ControllerNode
from .plant_node import PlantNode, run_nodes


def main(args=None) -> None:
    sys.exit(run_nodes([PlantNode, ControllerNode], args))


if __name__ == "__main__":
    main()
