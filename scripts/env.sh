# Sourced by every command that starts a node: keep DDS on loopback, give the run its own domain, pin BLAS threads.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 90) + 100 ))}
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# Console scripts of ament_python packages live in lib/<pkg> (where `ros2 run` looks); put them on PATH too.
for _d in "$_root"/.venv/lib/hand_*; do [ -d "$_d" ] && PATH="$_d:$PATH"; done
export PATH="$_root/.venv/bin:$PATH"
unset _root _d
