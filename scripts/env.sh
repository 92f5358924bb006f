#!/usr/bin/env bash
# Run a command inside the project environment: the .venv and the built workspace.
# Usage: scripts/env.sh COMMAND [ARGS...]
set -e
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/.venv/bin/activate"
# colcon's setup scripts read unset variables; source them without -u.
set +u
# shellcheck disable=SC1091
. "$root/install/setup.bash"
exec "$@"
