"""The simulated session's Fast DDS profile: loopback only, and only for Fast DDS."""

import xml.etree.ElementTree as ET

from swimmer_bringup.session.loopback_dds import PROFILE_FILE, loopback_environment

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_fast_dds_gets_a_loopback_profile_in_the_run_directory(tmp_path):
    env = loopback_environment(tmp_path, {})
    profile = tmp_path / PROFILE_FILE
    assert env == {
        'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile),
        'FASTDDS_DEFAULT_PROFILES_FILE': str(profile),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
    }
    root = ET.fromstring(profile.read_text())
    udp = root.find('.//p:transport_descriptor[p:type="UDPv4"]', NS)
    assert [a.text for a in udp.findall('p:interfaceWhiteList/p:address', NS)] == ['127.0.0.1']
    participant = root.find('p:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    assert participant.find('p:rtps/p:useBuiltinTransports', NS).text == 'false'
    builtin = participant.find('p:rtps/p:builtin', NS)
    addresses = [a.text for a in builtin.iter(f'{{{NS["p"]}}}address')]
    assert addresses == ['127.0.0.1', '127.0.0.1']  # discovery: unicast on loopback only
    assert builtin.find('p:metatrafficMulticastLocatorList', NS) is None


def test_another_rmw_is_left_as_configured(tmp_path):
    assert loopback_environment(tmp_path, {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}) == {}
    assert list(tmp_path.iterdir()) == []
    assert loopback_environment(tmp_path, {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'})
