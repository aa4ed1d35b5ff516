# Environment for running platoon_ros from the repository's .venv. Source it: `. scripts/ros_env.sh`.
# Safe under `set -u`. Keeps every DDS packet on loopback (config/fastdds_localhost.xml) and
# leaves ROS_DOMAIN_ID alone when the caller set one; `platoon run` and the tests allocate a free
# domain per run otherwise (platoon_ros/graph/ros_env.py).
_platoon_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
_platoon_venv="${PLATOON_VENV:-${_platoon_root}/.venv}"
export AMENT_PREFIX_PATH="${_platoon_venv}"
export PATH="${_platoon_venv}/bin:${PATH}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export FASTDDS_DEFAULT_PROFILES_FILE="${_platoon_root}/config/fastdds_localhost.xml"
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTDDS_DEFAULT_PROFILES_FILE}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export MPLBACKEND=Agg
unset _platoon_root _platoon_venv
