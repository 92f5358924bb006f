#!/usr/bin/env bash
# Build the colcon workspace with the ROS 2 wheels of .venv (see ../shared/ROS-FROM-PYPI.md):
# AMENT_PREFIX_PATH and CMAKE_PREFIX_PATH must name the venv, and CMake must use its Python.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/.venv"
# shellcheck disable=SC1091
. "$venv/bin/activate"
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
colcon --log-base log build --base-paths src --event-handlers console_cohesion- summary+ \
  --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF
# Bytecode for everything installed (our packages and rtht_msgs' generated modules; pip compiled the venv's):
# where PYTHONDONTWRITEBYTECODE is set, as on these hosts, every process that imports them would otherwise
# compile them again, about 0.3-0.5 s of each node's start-up.
python -m compileall -q -j 0 install > /dev/null
# `rtht` in .venv/bin: runs inside the built workspace without sourcing anything.
cat > "$venv/bin/rtht" <<WRAPPER
#!/usr/bin/env bash
exec "$root/scripts/env.sh" "$root/install/rtht_bringup/lib/rtht_bringup/rtht" "\$@"
WRAPPER
chmod +x "$venv/bin/rtht"
