# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The layers of docs/architecture.md as a tested rule: every import of the
package points down (or across its own layer), never up, and nothing below
the nodes imports ROS. Read from the code (ast), not run."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "orni_aero"
#: Layer of each module, bottom up (a module path prefix, most specific first).
LAYERS = [
    ("errors", 0), ("variants", 0), ("flap_sources", 0), ("timing", 0), ("report", 0),
    ("cdr", 0),
    ("aero", 1), ("config", 1),
    ("aircraft", 2),
    ("onboard", 3), ("design", 3), ("validation", 3),
    ("synthetic.flight", 3),
    ("mavlink", 4),
    ("replay", 5), ("synthetic", 5),
    ("nodes", 6), ("cli", 6), ("__main__", 6),
]
#: Modules of one layer that know nothing of each other: the model's numpy
#: kernel and the configuration schema meet only in aircraft.py.
SEPARATE = [("aero", "config"), ("config", "aero")]
ROS = ("rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "geometry_msgs",
       "sensor_msgs", "diagnostic_msgs", "visualization_msgs", "std_srvs", "rosgraph_msgs",
       "launch", "launch_ros")


def within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str) -> int:
    for prefix, layer in LAYERS:
        if module == prefix or module.startswith(prefix + "."):
            return layer
    raise AssertionError(f"orni_aero.{module} is in no layer of LAYERS")


def imports(path: Path) -> list[str]:
    """Every module a file imports (TYPE_CHECKING imports included: they
    are arrows too)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.append(node.module)
            names += [f"{node.module}.{alias.name}" for alias in node.names]
    return names


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        yield name.removesuffix(".__init__"), path


def upward_imports() -> list[str]:
    found = []
    for name, path in modules():
        if name == "__init__":
            continue
        own = layer_of(name)
        for imported in imports(path):
            if imported.startswith("orni_aero."):
                target = imported.removeprefix("orni_aero.")
                known = [p for p, _ in LAYERS if target == p or target.startswith(p + ".")]
                if known and layer_of(target) > own:
                    found.append(f"orni_aero.{name} (layer {own}) imports {imported} "
                                 f"(layer {layer_of(target)})")
                for importer, forbidden in SEPARATE:
                    if (within(name, importer) and within(target, forbidden)):
                        found.append(f"orni_aero.{name} imports {imported}: {importer} and "
                                     f"{forbidden} know nothing of each other")
            elif own < layer_of("nodes") and imported.split(".")[0] in ROS:
                found.append(f"orni_aero.{name} imports {imported}: ROS below the nodes")
    return found


def test_every_import_points_down_and_no_ros_below_the_nodes():
    assert upward_imports() == []


def test_the_layer_test_fails_on_an_upward_import(tmp_path, monkeypatch):
    """The rule bites: a model module that imported the estimator would be
    named."""
    fake = PACKAGE / "aero" / "model.py"
    text = fake.read_text() + "\nfrom orni_aero.onboard.estimator import AeroEstimator\n"
    monkeypatch.setattr(Path, "read_text",
                        lambda self, *a, **k: text if self == fake else
                        Path.read_bytes(self).decode())
    assert upward_imports() == ["orni_aero.aero.model (layer 1) imports "
                                "orni_aero.onboard.estimator (layer 3)",
                                "orni_aero.aero.model (layer 1) imports "
                                "orni_aero.onboard.estimator.AeroEstimator (layer 3)"]


def test_the_layer_test_fails_when_the_schema_imports_the_model(monkeypatch):
    """The configuration knows the variants' names (orni_aero.variants), not
    the model: an import of the model from config is named."""
    fake = PACKAGE / "config" / "checks.py"
    text = fake.read_text() + "\nfrom orni_aero.aero.wing import make_wing\n"
    monkeypatch.setattr(Path, "read_text",
                        lambda self, *a, **k: text if self == fake else
                        Path.read_bytes(self).decode())
    assert any("imports orni_aero.aero.wing: config and aero know nothing" in line
               for line in upward_imports())
