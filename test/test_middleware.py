"""The bundled Fast DDS profile: found, set before the ROS context starts unless the user
chose otherwise, and readable by Fast DDS itself."""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from muscle_ros.ros import middleware as mw

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
#: one marker set of the bundled arm scene with strain colours (doc/node.md)
MARKER_SET_BYTES = 4_917_634


def test_the_bundled_profile_is_found_in_the_source_tree():
    path = mw.bundled_profile_path()
    assert path == os.path.join(ROOT, "config", "fastdds_profile.xml")


def test_it_is_set_for_both_fast_dds_generations_when_nothing_is_set():
    env = {}
    path = mw.use_bundled_profile(env)
    assert path == mw.bundled_profile_path()
    assert env == {"FASTRTPS_DEFAULT_PROFILES_FILE": path, "FASTDDS_DEFAULT_PROFILES_FILE": path}


@pytest.mark.parametrize("var", mw.FASTDDS_ENV_VARS)
def test_the_users_profile_wins(var):
    env = {var: "/somewhere/theirs.xml"}
    assert mw.use_bundled_profile(env) == "/somewhere/theirs.xml"
    assert env == {var: "/somewhere/theirs.xml"}


@pytest.mark.parametrize("value", ["off", "OFF", "0", "false", "no", "none"])
def test_it_can_be_turned_off(value):
    env = {mw.PROFILE_ENV: value}
    assert mw.use_bundled_profile(env) is None
    assert env == {mw.PROFILE_ENV: value}


def test_another_profile_file_can_be_named(tmp_path):
    other = tmp_path / "mine.xml"
    other.write_text("<dds/>")
    env = {mw.PROFILE_ENV: str(other)}
    assert mw.use_bundled_profile(env) == str(other)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(other)
    env = {mw.PROFILE_ENV: str(tmp_path / "missing.xml")}
    assert mw.use_bundled_profile(env) is None
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in env


def test_another_rmw_is_left_alone():
    env = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert mw.use_bundled_profile(env) is None
    assert env == {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    env = {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    assert mw.use_bundled_profile(env) == mw.bundled_profile_path()


def _seconds(el) -> float:
    return float(el.findtext("d:sec", "0", NS)) + 1e-9 * float(el.findtext("d:nanosec", "0", NS))


def test_the_profile_holds_the_settings_the_stalls_need():
    root = ET.parse(mw.bundled_profile_path()).getroot()
    shm = [t for t in root.iterfind(".//d:transport_descriptor", NS)
           if t.findtext("d:type", "", NS) == "SHM"]
    assert len(shm) == 1
    assert int(shm[0].findtext("d:segment_size", "0", NS)) >= 2 * MARKER_SET_BYTES
    part = root.find(".//d:participant[@is_default_profile='true']", NS)
    ids = [e.text for e in part.iterfind("d:rtps/d:userTransports/d:transport_id", NS)]
    declared = {t.findtext("d:transport_id", "", NS): t.findtext("d:type", "", NS)
                for t in root.iterfind(".//d:transport_descriptor", NS)}
    assert sorted(declared[i] for i in ids) == ["SHM", "UDPv4"]
    assert part.findtext("d:rtps/d:useBuiltinTransports", "", NS) == "false"
    writer = root.find(".//d:data_writer[@is_default_profile='true']", NS)
    assert _seconds(writer.find("d:times/d:heartbeatPeriod", NS)) <= 0.1   # default 3 s
    assert _seconds(writer.find("d:times/d:nackResponseDelay", NS)) == 0.0


def test_fast_dds_reads_the_profile_without_complaint(tmp_path):
    """A process that starts the way the node does (profile set, then a ROS context and
    a node) prints no error from the XML parser and runs."""
    pytest.importorskip("rclpy")
    code = ("import rclpy\n"
            "from muscle_ros.ros.middleware import use_bundled_profile\n"
            "print('profile', use_bundled_profile())\n"
            "rclpy.init()\n"
            "n = rclpy.create_node('profile_check')\n"
            "p = n.create_publisher(__import__('std_msgs.msg', fromlist=['String']).String,"
            " 'chatter', 10)\n"
            "n.destroy_node(); rclpy.shutdown(); print('ok')\n")
    env = {k: v for k, v in os.environ.items()
           if k not in mw.FASTDDS_ENV_VARS and k != mw.PROFILE_ENV}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", ROS_DOMAIN_ID="231",
               PYTHONPATH=os.pathsep.join([ROOT] + [p for p in os.environ.get(
                   "PYTHONPATH", "").split(os.pathsep) if p]))
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert f"profile {mw.bundled_profile_path()}" in out and "ok" in out
    assert "XMLPARSER" not in out and "Error" not in out, out
