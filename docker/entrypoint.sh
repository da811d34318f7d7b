#!/bin/bash
# Container entry point: source ROS 2 and the cg-mrac workspace, then run the command given
# (docker run IMAGE ros2 run cg_plant plant_node ...; without a command: an interactive bash).
set -e
# shellcheck disable=SC1090,SC1091
source "/opt/ros/${ROS_DISTRO:-jazzy}/setup.bash"
# shellcheck disable=SC1091
source /cg_mrac/ros2_ws/install/setup.bash
exec "$@"
