"""The toolkit's Fast DDS discovery profile: a running graph is seen in milliseconds, not seconds.

Fast DDS (Jazzy's default middleware) announces each participant every 3 s. A participant that
joins a running graph is often seen by the others only at their next announcement, so a node
process or a ``ros2 --no-daemon`` call can wait up to 3 s before it sees the graph
(``bench/discovery.py`` measures the distribution: some joins are answered at once, the rest wait).
The profile ``fastdds_discovery.xml`` (installed beside this module) shortens the announcement
period to 0.2 s and changes nothing else.

``rtht run`` gives it to every process it starts and to its own participant; ``ros2 run`` users
export :data:`PROFILES_VARIABLE` themselves (docs/running-tests.md). A profile file of the user's
own, or another RMW than Fast DDS, is left alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

#: The environment variable through which Fast DDS 2.x reads a default XML profiles file.
PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
#: The same, as Fast DDS 3 names it (set by a user: their own profile, left alone).
PROFILES_VARIABLE_V3 = 'FASTDDS_DEFAULT_PROFILES_FILE'
#: The installed profile.
PROFILE = Path(__file__).with_name('fastdds_discovery.xml')


def fast_discovery_environment(environ: Mapping[str, str]) -> dict[str, str]:
    """Variables to add to ``environ`` so that a process started with it uses the toolkit's profile.

    Empty when the user has a profiles file of their own (either variable set) or the RMW is not
    Fast DDS (``RMW_IMPLEMENTATION`` unset means Fast DDS, Jazzy's default).
    """
    if environ.get(PROFILES_VARIABLE) or environ.get(PROFILES_VARIABLE_V3):
        return {}
    if not environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp').startswith('rmw_fastrtps'):
        return {}
    return {PROFILES_VARIABLE: str(PROFILE)}
