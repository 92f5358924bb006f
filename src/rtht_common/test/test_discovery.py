"""The toolkit's Fast DDS profile: what the installed file sets, and when it is given."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

from rtht_common.discovery import PROFILE, PROFILES_VARIABLE, fast_discovery_environment

NS = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _leaves(element: ElementTree.Element, path: str = '') -> dict[str, str]:
    name = element.tag.split('}')[-1]
    here = f'{path}/{name}' if path else name
    children = list(element)
    if not children:
        return {here: (element.text or '').strip()}
    found: dict[str, str] = {}
    for child in children:
        found.update(_leaves(child, here))
    return found


def test_the_installed_profile_is_the_default_participant_profile_with_only_a_fast_announcement() -> None:
    """One participant profile, the default one (every participant of the process takes it), whose only
    setting is the announcement period: 0.2 s, where Fast DDS's default is 3 s."""
    root = ElementTree.parse(PROFILE).getroot()
    participants = root.findall('dds:profiles/dds:participant', NS)
    assert len(participants) == 1 and participants[0].get('is_default_profile') == 'true'
    profiles = root.find('dds:profiles', NS)
    assert profiles is not None and list(profiles) == participants  # nothing else: no transports, no QoS
    leaves = _leaves(participants[0])
    prefix = 'participant/rtps/builtin/discovery_config/leaseAnnouncement'
    assert leaves == {f'{prefix}/sec': '0', f'{prefix}/nanosec': '200000000'}


def test_it_is_given_with_fast_dds_the_default_rmw() -> None:
    assert fast_discovery_environment({}) == {PROFILES_VARIABLE: str(PROFILE)}
    assert fast_discovery_environment({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}) == {PROFILES_VARIABLE: str(PROFILE)}
    assert fast_discovery_environment({'RMW_IMPLEMENTATION': 'rmw_fastrtps_dynamic_cpp'}) != {}


def test_a_profile_of_the_users_own_or_another_rmw_is_left_alone() -> None:
    assert fast_discovery_environment({PROFILES_VARIABLE: '/lab/profile.xml'}) == {}
    assert fast_discovery_environment({'FASTDDS_DEFAULT_PROFILES_FILE': '/lab/profile.xml'}) == {}
    assert fast_discovery_environment({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}) == {}
    assert fast_discovery_environment({'RMW_IMPLEMENTATION': 'rmw_zenoh_cpp'}) == {}
