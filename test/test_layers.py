# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The layers of docs/architecture.md as a tested rule: every import of the
package points down (or across its own layer), never up; no two modules
import each other, however many steps apart; and nothing below the nodes
imports ROS. Read from the code (ast), not run: absolute and relative
imports, imports inside functions and under TYPE_CHECKING (arrows too), and
``importlib.import_module``/``__import__`` of a literal name. An import whose
name is computed cannot be checked: below the nodes it is itself a finding.

Whether a module is ROS is told by where it comes from, not by a list kept
here: a package of the ament index, or installed by a ``ros-*`` wheel, or,
where it is not installed on this machine, a package released into Jazzy
(test/data/jazzy_packages.txt, from ros/rosdistro)."""

import ast
import importlib.metadata
import importlib.util
import sys
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "orni_aero"
JAZZY_PACKAGES = Path(__file__).resolve().parent / "data" / "jazzy_packages.txt"
#: Layer of each module, bottom up (a module path prefix, most specific first).
LAYERS = [
    ("errors", 0), ("variants", 0), ("flap_sources", 0), ("timing", 0), ("report", 0),
    ("cdr", 0),
    ("aero", 1), ("config", 1),
    ("aircraft", 2), ("flap_angles", 2),
    ("onboard", 3), ("design", 3), ("validation", 3),
    ("synthetic.flight", 3),
    ("sources", 4), ("link", 4),
    ("replay", 5), ("synthetic", 5),
    ("nodes", 6), ("cli", 6), ("__main__", 6),
]
NODES = 6
#: Modules of one layer that know nothing of each other: the model's numpy
#: kernel and the configuration schema meet only in aircraft.py.
SEPARATE = [("aero", "config"), ("config", "aero")]


def within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str) -> int:
    for prefix, layer in LAYERS:
        if within(module, prefix):
            return layer
    raise AssertionError(f"orni_aero.{module} is in no layer of LAYERS")


# --- what a file imports ----------------------------------------------------------


def _absolute(module: str, is_package: bool, level: int, name: str | None) -> str:
    """A relative import's absolute name (``from ..x import y`` in
    orni_aero.a.b is orni_aero.x)."""
    parts = ("orni_aero." + module).split(".")
    if not is_package:
        parts = parts[:-1]
    base = parts[:len(parts) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _literal_import(node: ast.Call) -> tuple[bool, str | None]:
    """Whether ``node`` calls importlib.import_module or __import__, and the
    name it imports where that is a literal (None: computed)."""
    f = node.func
    called = (isinstance(f, ast.Attribute) and f.attr == "import_module") or (
        isinstance(f, ast.Name) and f.id in ("import_module", "__import__"))
    if not called or not node.args:
        return called, None
    first = node.args[0]
    return True, first.value if isinstance(first, ast.Constant) and isinstance(
        first.value, str) else None


def imports(module: str, path: Path, text: str | None = None) -> tuple[list[str], list[int]]:
    """Every module a file imports (with each imported name as a possible
    submodule), and the lines of its computed imports."""
    names, computed = [], []
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text() if text is None else text)):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module if not node.level else _absolute(module, is_package,
                                                                  node.level, node.module)
            names.append(base)
            names += [f"{base}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Call):
            called, name = _literal_import(node)
            if called and name is None:
                computed.append(node.lineno)
            elif called:
                names.append(name)
    return names, computed


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        yield name.removesuffix(".__init__"), path


# --- whether a module is ROS --------------------------------------------------------


@cache
def _ament_packages() -> frozenset:
    try:
        from ament_index_python.packages import get_packages_with_prefixes
    except ImportError:
        return frozenset()
    return frozenset(get_packages_with_prefixes())


@cache
def _jazzy_packages() -> frozenset:
    return frozenset(line for line in JAZZY_PACKAGES.read_text().split()
                     if line and not line.startswith("#"))


@cache
def _distributions() -> dict:
    return importlib.metadata.packages_distributions()


@cache
def origin(top: str) -> str:
    """"stdlib", "ros" or "other" for a top-level module name: by the
    standard library's list, the ament index, the installed distribution,
    or Jazzy's released packages; "unknown" where none of them tells."""
    if top in sys.stdlib_module_names or top == "__future__":
        return "stdlib"
    if top in _ament_packages():
        return "ros"
    try:
        installed = importlib.util.find_spec(top) is not None
    except (ImportError, ValueError):
        installed = False
    if installed:
        distributions = _distributions().get(top, [])
        return "ros" if any(d.lower().startswith("ros-") for d in distributions) else "other"
    if top in _jazzy_packages():
        return "ros"
    # Not installed in this environment (the Jazzy stack's has no Dask): a
    # PyPI distribution of that name that requirements.txt pins is not ROS.
    return "other" if top.lower().replace("_", "-") in _required() else "unknown"


@cache
def _required() -> frozenset:
    """The distributions requirements.txt pins, by their normalized names."""
    text = (Path(__file__).resolve().parents[1] / "requirements.txt").read_text()
    return frozenset(line.split("==")[0].split("[")[0].strip().lower().replace("_", "-")
                     for line in text.splitlines() if "==" in line and not line.startswith("#"))


# --- the rules ------------------------------------------------------------------------


def findings(texts: dict[str, str] | None = None) -> list[str]:
    """Every import that breaks a rule, and every cycle. ``texts`` replaces
    the text of modules by name (the mutation tests)."""
    texts = texts or {}
    known = {name for name, _ in modules()}
    found, graph = [], {}
    for name, path in modules():
        if name == "__init__":
            continue
        own = layer_of(name)
        names, computed = imports(name, path, texts.get(name))
        if own < NODES:
            found += [f"orni_aero.{name}:{line} imports a computed name: it cannot be "
                      "checked below the nodes" for line in computed]
        arrows = graph.setdefault(name, set())
        for imported in names:
            top = imported.split(".")[0]
            if top == "orni_aero":
                target = imported.removeprefix("orni_aero.")
                if not any(within(target, p) for p, _ in LAYERS):
                    continue  # orni_aero itself
                if layer_of(target) > own:
                    found.append(f"orni_aero.{name} (layer {own}) imports {imported} "
                                 f"(layer {layer_of(target)})")
                for importer, forbidden in SEPARATE:
                    if within(name, importer) and within(target, forbidden):
                        found.append(f"orni_aero.{name} imports {imported}: {importer} and "
                                     f"{forbidden} know nothing of each other")
                module = target
                while module and module not in known:
                    module = module.rpartition(".")[0]
                if module and module != name and not within(name, module):
                    arrows.add(module)
            elif own < NODES and origin(top) == "ros":
                found.append(f"orni_aero.{name} imports {imported}: ROS below the nodes")
            elif own < NODES and origin(top) == "unknown":
                found.append(f"orni_aero.{name} imports {imported}: not installed here and "
                             "no Jazzy package: cannot tell whether it is ROS")
    return found + [f"import cycle: {' -> '.join(cycle)}" for cycle in cycles(graph)]


def cycles(graph: dict[str, set]) -> list[list[str]]:
    """One cycle through each strongly connected set of modules (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(_cycle_in(graph, set(component)))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _cycle_in(graph: dict[str, set], component: set) -> list[str]:
    """A path from the component's first module back to it."""
    start = min(component)
    path, seen = [start], {start}
    while True:
        step = sorted(graph[path[-1]] & component)
        if start in step and len(path) > 1:
            return [*path, start]
        nxt = next((w for w in step if w not in seen), start)
        if nxt == start:
            return [*path, start]
        path.append(nxt)
        seen.add(nxt)


def test_every_import_points_down_no_cycle_and_no_ros_below_the_nodes():
    assert findings() == []


def with_line(module: str, line: str) -> dict[str, str]:
    path = PACKAGE / (module.replace(".", "/") + ".py")
    return {module: path.read_text() + "\n" + line + "\n"}


# --- the rules bite -------------------------------------------------------------------


@pytest.mark.parametrize("line, expected", [
    ("from orni_aero.onboard.estimator import AeroEstimator",
     "orni_aero.aero.model (layer 1) imports orni_aero.onboard.estimator (layer 3)"),
    ("from ..onboard.estimator import AeroEstimator",
     "orni_aero.aero.model (layer 1) imports orni_aero.onboard.estimator (layer 3)"),
    ("from ..onboard import estimator",
     "orni_aero.aero.model (layer 1) imports orni_aero.onboard.estimator (layer 3)"),
    ("estimator = importlib.import_module('orni_aero.onboard.estimator')",
     "orni_aero.aero.model (layer 1) imports orni_aero.onboard.estimator (layer 3)"),
    ("estimator = __import__('orni_aero.onboard.estimator')",
     "orni_aero.aero.model (layer 1) imports orni_aero.onboard.estimator (layer 3)"),
    ("kind = importlib.import_module(NAME)",
     "imports a computed name: it cannot be checked below the nodes"),
    ("import tf2_ros", "orni_aero.aero.model imports tf2_ros: ROS below the nodes"),
    ("from rosidl_runtime_py.utilities import get_message",
     "orni_aero.aero.model imports rosidl_runtime_py.utilities: ROS below the nodes"),
    ("import ament_index_python", "orni_aero.aero.model imports ament_index_python: ROS"),
    ("import rclpy", "orni_aero.aero.model imports rclpy: ROS below the nodes"),
    ("import surely_no_such_module_here",
     "imports surely_no_such_module_here: not installed here and no Jazzy package"),
])
def test_the_layer_test_names_each_kind_of_import_that_breaks_the_rule(line, expected):
    """The rule bites on an upward import however it is written (absolute,
    relative, importlib, __import__), on a computed import, and on ROS
    packages it has no list of (tf2_ros is not installed here: Jazzy's
    package list tells)."""
    found = findings(with_line("aero.model", line))
    assert any(expected in f for f in found), found


def test_the_layer_test_names_a_cycle_within_a_layer():
    """Two modules of one layer that import each other, through a third:
    calibration importing the estimator (which imports calibration)."""
    found = findings(with_line("onboard.calibration", "import orni_aero.onboard.estimator"))
    assert found == ["import cycle: onboard.calibration -> onboard.estimator -> "
                     "onboard.calibration"], found


def test_the_layer_test_fails_when_the_schema_imports_the_model():
    """The configuration knows the variants' names (orni_aero.variants), not
    the model: an import of the model from config is named."""
    found = findings(with_line("config.checks", "from orni_aero.aero.wing import make_wing"))
    assert any("imports orni_aero.aero.wing: config and aero know nothing" in f
               for f in found)


def test_what_is_ros_is_told_by_origin():
    """The ament index, an installed ros-* wheel, or Jazzy's package list: ROS;
    an installed PyPI package and the standard library are not."""
    assert [origin(m) for m in ("rclpy", "std_msgs", "ament_index_python", "tf2_ros",
                                "numpy", "yaml", "rosbags", "json")] == \
        ["ros", "ros", "ros", "ros", "other", "other", "other", "stdlib"]


def test_a_log_replay_imports_nothing_of_the_live_link(tmp_path):
    """Reading a log is the readers' work alone: an in-process replay of a
    .tlog through the command's own entry point (a fresh interpreter, so no
    other test's imports count) leaves no module of orni_aero.link loaded,
    while opening a live link loads them (the check can fail)."""
    import subprocess
    import textwrap
    script = textwrap.dedent("""
        import sys
        from orni_aero.cli import main
        from orni_aero.config import load_config
        from orni_aero.synthetic.flight import Segment
        from orni_aero.synthetic.tlog import write_tlog
        log = sys.argv[1]
        write_tlog(log, load_config(), [Segment(2.0, (4.0, 4.0), (7.0, 7.0))], seed=1)
        try:
            main(["replay", log, "--csv", log + ".csv"])
        except SystemExit as end:
            assert not end.code, end.code
        print(sorted(m for m in sys.modules if m.startswith("orni_aero.link")))
        from orni_aero.link.live import open_live
        open_live("udpin:127.0.0.1:0", load_config()).stop()
        print("orni_aero.link.transport" in sys.modules)
    """)
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path / "f.tlog")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    replayed, opened = done.stdout.splitlines()[-2:]
    assert replayed == "[]", done.stdout
    assert opened == "True"


def test_a_live_url_is_no_reader_of_its_own():
    """The reader imports nothing of the live link: a live URL without a
    link to read is refused, naming the opener."""
    from orni_aero.config import load_config
    from orni_aero.sources.common import SourceError
    from orni_aero.sources.mavlink import MavlinkSource
    with pytest.raises(SourceError, match="a live link, not a log file .*open_live"):
        MavlinkSource("udpin:127.0.0.1:0", load_config())
