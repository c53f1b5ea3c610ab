"""The house: no import cycles, manifests that declare every import, one home per default, the
installed package running without the checkout."""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import ROOT

SRC = ROOT / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file())

#: Third-party imports -> (pip name for setup.py install_requires or None, package.xml key).
#: ROS packages come from the ROS install (or the ros-jazzy-* wheels), so they go in package.xml only.
THIRD_PARTY = {
    "numpy": ("numpy", "python3-numpy"),
    "numba": ("numba", "python3-numba"),
    "matplotlib": ("matplotlib", "python3-matplotlib"),
    "mpl_toolkits": ("matplotlib", "python3-matplotlib"),  # matplotlib's own 3D toolkit
    "yaml": ("PyYAML", "python3-yaml"),
    "mcap": ("mcap", "python3-mcap-pip"),
    "mcap_ros2": ("mcap-ros2-support", "python3-mcap-ros2-support-pip"),
    "scipy": ("scipy", "python3-scipy"),
    "foxglove": ("foxglove-sdk", "python3-foxglove-sdk-pip"),
    "zstandard": ("zstandard", "python3-zstandard"),
    "lz4": ("lz4", "python3-lz4"),
    "websockets": ("websockets", "python3-websockets"),
    "distributed": ("distributed", "python3-distributed"),
    "quanser": (None, None),  # Quanser's SDK: not installable by this project (imported lazily, README)
}
ROS = {"rclpy", "rcl_interfaces", "builtin_interfaces", "sensor_msgs", "std_msgs", "std_srvs", "diagnostic_msgs",
       "rosgraph_msgs", "ament_index_python", "lifecycle_msgs"}


def _modules(pkg: str) -> dict[str, Path]:
    base = SRC / pkg
    out = {}
    for f in sorted((base / pkg).rglob("*.py")):
        parts = f.relative_to(base).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = f
    return out


ALL = {name: f for pkg in PACKAGES for name, f in _modules(pkg).items()}


def _imports(name: str, f: Path) -> set[str]:
    """Every module ``name`` imports, at any depth of the file (lazy imports included), resolved."""
    package = name if f.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names}  # "from pkg import module"
    return out


def _graph() -> dict[str, set[str]]:
    return {name: {m for m in _imports(name, f) if m in ALL and m != name} for name, f in ALL.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_among_the_projects_modules():
    graph = _graph()
    assert len(graph) > 40 and "heli_bringup.cli" in graph
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_nothing_imports_the_cli_and_imports_run_one_way():
    """CLI verbs -> library -> the other packages: no module outside heli_bringup.cli imports it, and no other
    package imports heli_bringup."""
    graph = _graph()
    inside = lambda m: m == "heli_bringup.cli" or m.startswith("heli_bringup.cli.")  # noqa: E731
    assert not [m for m, deps in graph.items() if any(inside(d) for d in deps) and not inside(m)
                and m != "heli_bringup.__main__"]
    assert not [m for m, deps in graph.items()
                if not m.startswith("heli_bringup") and any(d.startswith("heli_bringup") for d in deps)]


#: The packages' layers: a package imports only packages of lower layers (never sideways, never up).
LAYERS = {"heli_msgs_py": 0, "heli_nodekit": 1, "heli_sim": 2, "heli_bag": 2, "heli_foxglove": 2,
          "heli_control": 3, "heli_driver": 3, "heli_bringup": 4}
NODE_PACKAGES = ("heli_msgs_py", "heli_nodekit", "heli_sim", "heli_control", "heli_driver")


def _package_edges() -> set[tuple[str, str]]:
    return {(m.split(".")[0], d.split(".")[0]) for m, deps in _graph().items() for d in deps
            if m.split(".")[0] != d.split(".")[0]}


def test_every_package_has_a_layer_and_imports_only_lower_layers():
    assert set(LAYERS) == set(PACKAGES)
    upward = sorted((a, b) for a, b in _package_edges() if LAYERS[b] >= LAYERS[a])
    assert upward == [], f"imports that go sideways or up: {upward}"


def test_the_layer_check_sees_a_wrong_way_import():
    """heli_driver -> heli_control (what heli_driver/composed.py once did) would be refused."""
    assert LAYERS["heli_control"] >= LAYERS["heli_driver"]


def _requires_closure(pkg: str) -> set[str]:
    """Every requirement ``pkg`` installs: its own and its sibling packages', transitively."""
    seen, todo, out = set(), [pkg], set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        for r in _setup_requires(p):
            (todo.append(r) if r in PACKAGES else out.add(r))
            out.add(r)
    return out


@pytest.mark.parametrize("pkg", NODE_PACKAGES)
def test_node_packages_install_no_observer(pkg):
    """A node package pulls in neither the bag stack nor the Foxglove server (nor their packages)."""
    needs = _requires_closure(pkg)
    assert not needs & {"heli_bag", "heli_foxglove", "heli_bringup", "mcap", "foxglove-sdk", "zstandard", "lz4"}, \
        f"{pkg} installs {sorted(needs)}"
    _, xml_deps = _package_xml(pkg)
    assert not xml_deps & {"heli_bag", "heli_foxglove", "python3-mcap-pip", "python3-foxglove-sdk-pip"}


def test_heli_control_is_the_algorithm_core_and_its_nodes_only():
    """No ROS in heli_control outside its two nodes."""
    nodes = {"heli_control.controller_node", "heli_control.quantizer_node"}
    for name, f in _modules("heli_control").items():
        if name in nodes:
            continue
        tops = {m.split(".")[0] for m in _imports(name, f)}
        assert not tops & ROS, f"{name} imports {sorted(tops & ROS)}"


def test_no_library_code_in_scripts_and_no_test_extends_sys_path():
    assert not list((ROOT / "scripts").glob("*.py"))
    for f in sorted((ROOT / "tests").glob("*.py")):
        text = f.read_text()
        assert not re.search(r"sys\.path\.(insert|append)", text), f.name


def _setup_requires(pkg: str) -> set[str]:
    tree = ast.parse((SRC / pkg / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "install_requires":
            return {ast.literal_eval(e) for e in node.value.elts}
    return set()


def _package_xml(pkg: str) -> tuple[str, set[str]]:
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    return root.findtext("name"), {e.text for e in root if e.tag in ("exec_depend", "depend")}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_manifests_declare_every_import(pkg):
    """Every third-party and sibling import of a package is in its setup.py and its package.xml;
    every ROS package it imports is in its package.xml."""
    name, xml_deps = _package_xml(pkg)
    assert name == pkg
    requires = _setup_requires(pkg)
    tops = set()
    for mod, f in _modules(pkg).items():
        tops |= {m.split(".")[0] for m in _imports(mod, f)}
    tops -= set(sys.stdlib_module_names) | {"__future__", pkg}
    unknown = tops - set(THIRD_PARTY) - ROS - set(PACKAGES)
    assert not unknown, f"{pkg} imports {sorted(unknown)}: add them to THIRD_PARTY or ROS here, and to the manifests"
    for top in sorted(tops):
        if top in PACKAGES:
            assert top in requires and top in xml_deps, f"{pkg}: sibling {top} not declared"
        elif top in ROS:
            assert top in xml_deps, f"{pkg}: ROS package {top} not in package.xml"
        else:
            pip_name, key = THIRD_PARTY[top]
            if pip_name is not None:
                assert pip_name in requires, f"{pkg}: {pip_name} not in setup.py install_requires"
                assert key in xml_deps, f"{pkg}: {key} not in package.xml"


def test_the_manifest_check_sees_an_undeclared_import():
    """The check above would fail on heli_sim if it imported matplotlib (its manifests do not have it)."""
    assert "matplotlib" not in _setup_requires("heli_sim") and "python3-matplotlib" not in _package_xml("heli_sim")[1]


def _literals(value) -> list[str]:
    """Where the positive numeric literal ``value`` appears in src/ (``file:line``; ``-value`` is another
    number, e.g. case 2's uncertainty -0.6)."""
    out = []
    for name, f in ALL.items():
        tree = ast.parse(f.read_text())
        negated = {id(n.operand) for n in ast.walk(tree) if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and id(node) not in negated \
                    and not isinstance(node.value, bool) and node.value == value:
                out.append(f"{f.relative_to(SRC)}:{node.lineno}")
    return out


def _bound_to(names: set[str]) -> list[str]:
    """Where a number is written as the value of one of ``names``: an assignment, a keyword argument,
    a parameter default, a ``.get("name", number)`` or a ``ParamSpec("name", number, ...)``."""
    out = []
    for _mod, f in ALL.items():
        out += [f"{f.relative_to(SRC)}:{line}" for line in _bound_in(ast.parse(f.read_text()), names)]
    return sorted(out)


def _bound_in(tree, names: set[str]) -> list[int]:
    out = []
    for node in ast.walk(tree):
        hits = []
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id in names for t in targets):
                hits.append(node.value)
        elif isinstance(node, ast.keyword) and node.arg in names:
            hits.append(node.value)
        elif isinstance(node, ast.arguments):
            args = node.posonlyargs + node.args
            hits += [d for a, d in zip(args[len(args) - len(node.defaults):], node.defaults) if a.arg in names]
            hits += [d for a, d in zip(node.kwonlyargs, node.kw_defaults) if d is not None and a.arg in names]
        elif isinstance(node, ast.Call) and len(node.args) >= 2 and isinstance(node.args[0], ast.Constant) \
                and node.args[0].value in names:
            hits.append(node.args[1])
        out += [h.lineno for h in hits if isinstance(h, ast.Constant) and isinstance(h.value, float)]
    return out


def test_one_home_for_the_voltage_limit_and_the_quantizers_defaults():
    """24 V is written once (heli_sim.model.VOLTAGE_LIMIT), delta and u_min once (heli_control.quantizer)."""
    assert _literals(24.0) == ["heli_sim/heli_sim/model.py:" + str(_line("heli_sim.model", "VOLTAGE_LIMIT = 24.0"))]
    home = "heli_control/heli_control/quantizer.py:"
    assert _bound_to({"delta", "DELTA"}) == [home + str(_line("heli_control.quantizer", "DELTA = 0.025"))]
    assert _bound_to({"u_min", "U_MIN"}) == [home + str(_line("heli_control.quantizer", "U_MIN = 0.6"))]
    # the driver's own clamp (18 V, below the amplifiers' 24 V) is its one home
    assert _bound_to({"voltage_limit", "limit"}) == ["heli_driver/heli_driver/safety.py:" + str(
        _line("heli_driver.safety", "    voltage_limit: float = 18.0"))]


def test_the_home_check_sees_a_second_default():
    """The check above finds a default written again in any of the forms it looks for."""
    src = ("def f(delta=0.025, *, u_min=0.6):\n    return q.get('delta', 0.025)\n"
           "DELTA = 0.025\nx: float = 0.5\nParamSpec('delta', 0.025)\ng(delta=0.03)\n")
    assert sorted(_bound_in(ast.parse(src), {"delta", "DELTA"})) == [1, 2, 3, 5, 6]
    assert _bound_in(ast.parse(src), {"u_min"}) == [1]


def _line(module: str, text: str) -> int:
    return next(i for i, line in enumerate(ALL[module].read_text().splitlines(), 1) if line.startswith(text))


def test_the_controller_list_is_written_once():
    """The controller names appear as a literal sequence only in heli_control's top (light: a parser imports it)."""
    found = []
    for name, f in ALL.items():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, (ast.Tuple, ast.List)):
                items = {e.value for e in node.elts if isinstance(e, ast.Constant)}
                if {"irlc", "pd"} <= items:
                    found.append(name)
    assert found == ["heli_control"]


def test_defaults_agree_across_batch_nodes_and_yaml():
    import yaml

    from heli_control.experiment import Scenario
    from heli_control.irlc import IRLCParams
    from heli_control.pd import PDParams
    from heli_control.quantizer import DELTA, U_MIN, HysteresisQuantizer
    from heli_control.quantizer_node import quantizer_specs
    from heli_driver.safety import MAX_VOLTAGE
    from heli_sim.model import VOLTAGE_LIMIT

    q = {s.name: s.default for s in quantizer_specs()}
    assert Scenario().voltage_limit == IRLCParams().voltage_limit == PDParams().voltage_limit == q["limit"] \
        == MAX_VOLTAGE == VOLTAGE_LIMIT
    assert (Scenario().delta, Scenario().u_min) == (q["delta"], q["u_min"]) == (DELTA, U_MIN)
    assert (HysteresisQuantizer().delta, HysteresisQuantizer().u_min) == (DELTA, U_MIN)
    hw = yaml.safe_load((ROOT / "config" / "hardware.yaml").read_text())
    assert hw["heli_quantizer"]["ros__parameters"]["limit"] == hw["heli_controller"]["ros__parameters"]["voltage_limit"]
    assert hw["heli_driver"]["ros__parameters"]["voltage_limit"] <= MAX_VOLTAGE


def test_every_read_only_field_is_refused_by_set_params():
    """One list of read-only IRLC fields: the node spec's read_only flags and set_params both use it."""
    from dataclasses import replace

    from heli_control.controller_params import controller_specs
    from heli_control.irlc import READ_ONLY, ControllerConfigError, IRLCController, IRLCParams
    from heli_sim.presets import plant_params

    specs = {s.name: s for s in controller_specs()}
    assert {n for n in READ_ONLY} == {n for n,
                                      s in specs.items() if s.read_only and n in IRLCParams.__dataclass_fields__}
    p = IRLCParams()
    ctrl = IRLCController(p, plant_params("paper"))
    other = {"critic_counts": (3, 4, 2, 2), "critic_half_ranges": (0.3, 0.281, 0.02, 0.02),
             "actor_counts": (3, 4, 2, 2, 2, 2), "actor_half_ranges": (0.3, 0.281, 0.5, 0.5, 0.5, 0.5),
             "width_c": 2.0, "width_a": 2.0, "cost": "quadratic", "critic_form": "printed", "use_critic": False,
             "barrier": False}
    assert set(other) == READ_ONLY
    for name, value in other.items():
        with pytest.raises(ControllerConfigError, match=f"{name} is read-only"):
            ctrl.set_params(replace(p, **{name: value}))
    ctrl.set_params(replace(p, k1=(12.0, 12.0)))  # a live field goes through


def test_internal_labels_name_what_the_kernel_writes_under_them():
    """The labels are the kernel's output layout: after one step, z1 is x1 - x_d, kappa/zeta are the
    estimates and the weight norms are those of the weights, each under its own label."""
    import numpy as np

    from heli_control.controllers import make_controller
    from heli_control.irlc import INTERNAL_LABELS
    from heli_control.irlc_kernel import INTERNAL_LABELS as KERNEL_LABELS
    from heli_control.reference import SineReference
    from heli_sim.presets import plant_params

    assert INTERNAL_LABELS is KERNEL_LABELS
    ctrl = make_controller("irlc", plant_params("paper"))
    ref = SineReference()
    y = np.array([0.05, -0.03, 0.2, 0.1])
    ctrl.update(0.0, 0.0, y, ref(0.0))
    ctrl.update(0.002, 0.002, y + 0.001, ref(0.002))
    v = dict(zip(INTERNAL_LABELS, ctrl.internals()))
    xd = ref(0.002).xd
    assert v["z1_pitch"] == pytest.approx(y[0] + 0.001 - xd[0]) and v["z1_yaw"] == pytest.approx(y[1] + 0.001 - xd[1])
    assert v["kappa_hat"] == ctrl.kappa and v["zeta_hat"] == ctrl.zeta
    assert v["actor_weight_norm"] == pytest.approx(np.linalg.norm(ctrl.Wa))
    assert v["critic_weight_norm"] == pytest.approx(np.linalg.norm(ctrl.Wc))
    assert v["saturated"] in (0.0, 1.0)


#: What the size rules leave out: the numba kernel (one compiled function on purpose) and the emulated HIL
#: (it mirrors one documented API, call for call).
LONG_FUNCTION_OK = {"heli_control.irlc_kernel.irlc_step"}
LONG_MODULE_OK = {"heli_driver.emulated_hil"}
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500


def _function_sizes() -> list[tuple[int, str]]:
    out = []
    for name, f in ALL.items():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((node.end_lineno - node.lineno + 1, f"{name}.{node.name}"))
    return sorted(out, reverse=True)


def test_no_function_is_over_80_lines_and_no_module_over_500():
    sizes = _function_sizes()
    print("\n[house] the ten largest functions: " + ", ".join(f"{n} {q}" for n, q in sizes[:10]))
    assert [(n, q) for n, q in sizes if n > MAX_FUNCTION_LINES and q not in LONG_FUNCTION_OK] == []
    long = {name: len(f.read_text().splitlines()) for name, f in ALL.items()}
    assert {m: n for m, n in long.items() if n > MAX_MODULE_LINES and m not in LONG_MODULE_OK} == {}


def test_the_size_rule_measures_a_function_from_def_to_its_last_line():
    src = "def f():\n" + "    x = 1\n" * 85 + "\n\ndef g():\n    return 2\n"
    sizes = sorted(n.end_lineno - n.lineno + 1 for n in ast.walk(ast.parse(src)) if isinstance(n, ast.FunctionDef))
    assert sizes == [2, 86]
