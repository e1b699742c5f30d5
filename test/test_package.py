# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The colcon-installed ament_python package, as a ROS user meets it.

Needs `scripts/setup` (colcon build) and the environment of scripts/env.sh,
which scripts/test provides."""

import ast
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


@pytest.mark.ros
def test_ament_index_finds_the_installed_config():
    share = share_directory()
    installed = share / "config" / "ornithopter.yaml"
    assert installed.read_text() == (ROOT / "config" / "ornithopter.yaml").read_text()
    assert (share / "package.xml").is_file()


def launch_calls(source: str) -> list[ast.Call]:
    """The calls in a launch file's generate_launch_description, as written."""
    tree = ast.parse(source)
    function = next(n for n in tree.body if isinstance(n, ast.FunctionDef)
                    and n.name == "generate_launch_description")
    return [n for n in ast.walk(function) if isinstance(n, ast.Call)]


def keywords(call: ast.Call) -> dict:
    return {k.arg: k.value for k in call.keywords}


def console_scripts() -> set[str]:
    setup = ast.parse((ROOT / "setup.py").read_text())
    scripts = next(n for n in ast.walk(setup) if isinstance(n, ast.Constant)
                   and n.value == "console_scripts")
    entries = next(n for n in ast.walk(setup) if isinstance(n, ast.Dict)
                   and scripts in n.keys)
    items = entries.values[entries.keys.index(scripts)].elts
    return {item.value.split("=")[0].strip() for item in items}


@pytest.mark.ros
def test_launch_file_starts_installed_executables_with_its_arguments():
    """ROS 2's launch is not installable from PyPI here, so the installed
    launch file is read as Python source: every Node is one of this
    package's executables, every LaunchConfiguration it uses is declared,
    and the nodes get the params file, use_sim_time and the namespace."""
    launch = share_directory() / "launch" / "orni_aero.launch.py"
    calls = launch_calls(launch.read_text())
    names = [c.func.id for c in calls if isinstance(c.func, ast.Name)]
    declared = {c.args[0].value for c in calls
                if isinstance(c.func, ast.Name) and c.func.id == "DeclareLaunchArgument"}
    used = {c.args[0].value for c in calls
            if isinstance(c.func, ast.Name) and c.func.id == "LaunchConfiguration"}
    assert used == declared == {"params_file", "mavlink_url", "namespace", "use_sim_time",
                                "optimizer", "bridge"}
    nodes = [keywords(c) for c in calls if isinstance(c.func, ast.Name) and c.func.id == "Node"]
    executables = {node["executable"].value for node in nodes}
    assert executables == {"aero_node", "mavlink_bridge", "optimizer_node"}
    assert executables <= console_scripts()
    forms = {}
    for node in nodes:
        assert node["package"].value == "orni_aero"
        assert isinstance(node["namespace"], ast.Name)
        parameters = [ast.unparse(p) for p in node["parameters"].elts]
        assert parameters[0] == "params"
        forms[node["executable"].value, ast.unparse(node["condition"])] = parameters
    # By default one process: aero_node reads mavlink_url itself; with
    # bridge:=true, the bridge reads it and aero_node follows its /clock.
    assert forms["aero_node", "UnlessCondition(bridge)"] == ["params", "url"]
    assert forms["mavlink_bridge", "IfCondition(bridge)"] == ["params", "sim_time", "url"]
    assert forms["aero_node", "IfCondition(bridge)"] == ["params", "sim_time"]
    assert names.count("LaunchDescription") == 1


def test_launch_file_builds_its_launch_description():
    """Where ROS 2's launch is installed (a Jazzy machine), build the real
    LaunchDescription."""
    try:
        from launch_ros.actions import Node  # noqa: F401

        from launch import LaunchDescription  # noqa: F401
    except ImportError:
        pytest.skip("ROS 2 launch and launch_ros are not installable from PyPI; the "
                    "structure is checked by the test above")
    import runpy
    launch = share_directory() / "launch" / "orni_aero.launch.py"
    description = runpy.run_path(str(launch))["generate_launch_description"]()
    names = {type(e).__name__ for e in description.entities}
    assert {"DeclareLaunchArgument", "Node"} <= names


def test_package_xml_is_format_3_with_the_runtime_dependencies():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "orni_aero"
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root.findall("exec_depend")}
    for key in ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "diagnostic_msgs",
                "visualization_msgs", "std_srvs", "ament_index_python", "python3-numpy",
                "python3-scipy", "python3-yaml", "python3-pymavlink-pip", "python3-serial",
                "python3-rosbags-pip", "rcl_interfaces", "builtin_interfaces",
                "rosgraph_msgs"):
        assert key in depends, key
    # Each python3-* key is one that rosdep resolves (checked by hand against
    # ros/rosdistro rosdep/python.yaml, 2026-08): pymavlink has only a -pip key.
    assert "python3-pymavlink" not in depends
    assert {e.text for e in root.findall("test_depend")} >= {
        "python3-pytest", "python3-hypothesis", "mcap-ros2-support"}
    # Each license names its file, and the file is there.
    licenses = {e.text: e.get("file") for e in root.findall("license")}
    assert set(licenses) == {"Apache-2.0", "MIT"}
    assert "Apache License" in (ROOT / licenses["Apache-2.0"]).read_text()
    assert "MIT" in (ROOT / licenses["MIT"]).read_text()


def test_every_dependency_of_package_xml_is_a_rosdep_key_or_a_jazzy_package():
    """`rosdep install --from-paths src` resolves every key: each is a key of
    rosdistro's rosdep files or a package released into Jazzy (a copy of
    those keys, with their commit, in test/data); a buildtool_depend on
    ament_python (a build type, not a key) would make it fail."""
    import yaml
    known = yaml.safe_load((ROOT / "test/data/rosdistro_jazzy_keys.yaml").read_text())
    root = ET.parse(ROOT / "package.xml").getroot()
    keys = [e.text for e in root if e.tag.endswith("depend")]
    assert keys and "ament_python" not in keys
    unknown = [key for key in keys if key not in known]
    assert not unknown, f"not in rosdistro (check it, then add to test/data): {unknown}"
    assert set(known.values()) <= {"rosdep/base.yaml", "rosdep/python.yaml",
                                   "jazzy/distribution.yaml"}


def test_every_source_file_carries_its_copyright_and_licence():
    """ament_copyright's rule, checked here (ruff stands in for ament_lint's
    linters, which are not on PyPI: docs/development.md)."""
    sources = [p for d in ("orni_aero", "test", "bench", "tools", "launch")
               for p in (ROOT / d).rglob("*.py")] + [ROOT / "setup.py"]
    missing = [str(p.relative_to(ROOT)) for p in sources
               if "SPDX-License-Identifier: Apache-2.0" not in p.read_text()[:300]]
    assert not missing, missing


def test_the_changelog_is_bloom_s_and_names_this_version():
    root = ET.parse(ROOT / "package.xml").getroot()
    changelog = (ROOT / "CHANGELOG.rst").read_text().splitlines()
    assert changelog[1] == "Changelog for package orni_aero"
    assert any(line.startswith(root.findtext("version") + " (") for line in changelog)


@pytest.mark.ros
@pytest.mark.parametrize("name", ["orni-aero"])  # the nodes: test_ros_nodes.py
def test_installed_executable_runs_like_ros2_run(name):
    exe = installed_executable(name)
    assert os.access(exe, os.X_OK), exe
    params = share_directory() / "config" / "ornithopter.yaml"
    proc = subprocess.run([str(exe), "evaluate", "-c", str(params), "--json"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    from orni_aero.aircraft import evaluate_config
    from orni_aero.config import load_config
    expected = evaluate_config(load_config(params))
    assert json.loads(proc.stdout)["lift_to_weight"] == pytest.approx(expected.lift_to_weight,
                                                                      rel=1e-12)


def test_the_readme_topic_table_is_the_outputs_table():
    """Every output of aero_node's table (onboard/outputs.py: its publishers
    and the bag) is in the README's topic table, and nothing else is out."""
    import re

    from orni_aero.onboard.outputs import OUTPUTS
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    listed = set()
    for line in readme.splitlines():
        cells = line.split("|")
        if len(cells) > 4 and cells[3].strip().startswith("out"):
            listed |= set(re.findall(r"`([^`]+)`", cells[1]))
    assert listed == {o.topic for o in OUTPUTS}


def test_the_readme_topic_table_lists_every_input_of_the_table():
    """Every input topic of the inputs' table (onboard/inputs.py: aero_node's
    subscriptions, the bridge's publishers, the bag) is in the README's topic
    table as an input with its type, and nothing else is in."""
    import re

    from orni_aero.onboard.inputs import INPUT_TOPICS
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    listed = {}
    for line in readme.splitlines():
        cells = line.split("|")
        if len(cells) > 4 and cells[3].strip().startswith("in"):
            topics = re.findall(r"`([^`]+)`", cells[1])
            types = [t.strip() for t in cells[2].split(",")]
            for topic, msg_type in zip(topics, types * len(topics) if len(types) == 1
                                       else types, strict=True):
                listed[topic] = msg_type
    assert {t: m.rpartition("/")[2] for t, m in listed.items()} == \
        {t: m.rpartition("/")[2] for t, m in INPUT_TOPICS.items()}
