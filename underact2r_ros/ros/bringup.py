"""bringup: plant_sim and controller in one process (one executor), no launch file needed.

    ros2 run underact2r_ros bringup --ros-args --params-file config/params.yaml
"""

from __future__ import annotations

import sys

from underact2r_ros.config.table import CONTROLLER_NODE, PLANT_NODE
from underact2r_ros.ros.controller_node import ControllerNode
from underact2r_ros.ros.plant_node import PlantNode
from underact2r_ros.ros.runtime import run_nodes


def main(args=None) -> None:
    sys.exit(run_nodes([PlantNode, ControllerNode], (PLANT_NODE, CONTROLLER_NODE),
                       "the simulated arm and the controller in one process (bringup)", args))


if __name__ == "__main__":
    main()
