"""The colcon-installed ament_python package, as a ROS user meets it.

Needs `scripts/setup` (colcon build) and the environment of scripts/env.sh,
which scripts/test provides."""

import json
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def share_directory():
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("orni_aero"))


def installed_executable(name):
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix("orni_aero")) / "lib" / "orni_aero" / name


def test_ament_index_finds_the_installed_config():
    share = share_directory()
    installed = share / "config" / "ornithopter.yaml"
    assert installed.read_text() == (ROOT / "config" / "ornithopter.yaml").read_text()
    assert (share / "package.xml").is_file()


def test_launch_file_is_installed_and_declarative():
    launch = share_directory() / "launch" / "orni_aero.launch.py"
    source = launch.read_text()
    compile(source, str(launch), "exec")  # launch itself is not installable here
    for executable in ("aero_node", "mavlink_bridge"):
        assert f'executable="{executable}"' in source
    assert "ornithopter.yaml" in source


def test_package_xml_is_format_3_with_the_runtime_dependencies():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "orni_aero"
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root.findall("exec_depend")}
    for key in ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "diagnostic_msgs",
                "visualization_msgs", "std_srvs", "ament_index_python", "python3-numpy",
                "python3-scipy", "python3-yaml", "python3-pymavlink"):
        assert key in depends, key


@pytest.mark.parametrize("name", ["orni-aero"])  # the nodes: test_ros_nodes.py
def test_installed_executable_runs_like_ros2_run(name):
    exe = installed_executable(name)
    assert os.access(exe, os.X_OK), exe
    params = share_directory() / "config" / "ornithopter.yaml"
    proc = subprocess.run([str(exe), "evaluate", "-c", str(params), "--json"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    from orni_aero.aero.build import evaluate_config
    from orni_aero.config import load_config
    expected = evaluate_config(load_config(params))
    assert json.loads(proc.stdout)["lift_to_weight"] == pytest.approx(expected.lift_to_weight,
                                                                      rel=1e-12)
