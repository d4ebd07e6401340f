"""The ROS packaging facts, checked offline: package.xml, setup.py, the launch file,
the RViz config and the Foxglove layout.

* package.xml parses, is format 3, and every dependency is a key rosdep resolves:
  a ROS package of the Jazzy distribution or a rosdep rule (lists below, with their
  source). Every Python package imported anywhere in ``muscle_ros/``, ``launch/``
  and ``test/`` maps to a declared key.
* setup.py declares pytest as its test dependency the way colcon's Python test step
  looks for it (``tests_require`` or ``extras_require['test']``); without it
  ``colcon test`` runs unittest and finds nothing. From the package folder, as
  colcon runs it, ``python -m pytest`` collects this suite.
* The launch file is read as source (launch is not installed here): it compiles,
  imports only launch and launch_ros, and names only real packages, executables,
  files and the parameters the node declares.
* The RViz config and the Foxglove layout name the topics, frame and QoS the node
  really uses: one test starts the node on the bundled arm scene and compares.
"""
from __future__ import annotations

import ast
import hashlib
import json
import pathlib
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
LAUNCH = REPO / "launch" / "muscle_node.launch.py"
RVIZ = REPO / "rviz" / "muscle_ros.rviz"
FOXGLOVE = REPO / "config" / "foxglove_layout.json"

# ----------------------------------------------------------------------------
# The keys rosdep resolves that this package may use.
#
# ROS packages: released in ROS 2 Jazzy (rosdistro, jazzy/distribution.yaml:
# rclpy and builtin_interfaces/rcl_interfaces from the rclpy and rcl_interfaces
# repositories, the message packages from common_interfaces, launch, launch_ros
# (ros2launch), robot_state_publisher, rviz (rviz2); rosgraph_msgs from rcl_interfaces).
ROS_PACKAGES = frozenset({
    "rclpy", "rcl_interfaces", "builtin_interfaces",
    "sensor_msgs", "visualization_msgs", "diagnostic_msgs", "std_msgs", "std_srvs",
    "geometry_msgs", "rosgraph_msgs",
    "launch", "launch_ros", "ros2launch", "robot_state_publisher", "rviz2",
})
# rosdep rules: keys of rosdistro's rosdep/python.yaml (ros/rosdistro, as of
# August 2026). python3-* keys map to the distribution's packages (Ubuntu Noble
# has each of these); the -pip keys and mcap-ros2-support install from PyPI.
# There is no key for mcap alone, nor python3-mcap-pip: mcap-ros2-support (the
# pip package) requires mcap and provides mcap_ros2.
ROSDEP_KEYS = frozenset({
    "python3-numpy", "python3-scipy", "python3-yaml", "python3-numba",
    "python3-matplotlib", "python3-tqdm", "python3-pytest", "python3-hypothesis",
    "python3-trimesh-pip", "python3-rosbags-pip", "mcap-ros2-support",
})
KNOWN_KEYS = ROS_PACKAGES | ROSDEP_KEYS

# Import name -> the key that provides it. ROS packages are imported by their
# package name; a third-party import missing here fails the test below: find its
# key in rosdep/python.yaml (or ask for one) before using it.
IMPORT_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "matplotlib": "python3-matplotlib",
    "mpl_toolkits": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "trimesh": "python3-trimesh-pip",
    "rosbags": "python3-rosbags-pip",
    "mcap": "mcap-ros2-support",
    "mcap_ros2": "mcap-ros2-support",
    "pytest": "python3-pytest",
    "_pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    **{name: name for name in ROS_PACKAGES},
}
# The import names the ROS Python packages bring besides their package name.
IMPORT_KEYS.update({"rpyutils": "rclpy"})
# Pip packages that rosdep has no key for: they cannot be declared in package.xml, so
# each must be pinned in requirements.txt and named in a package.xml comment instead.
PIP_ONLY = frozenset({"bvhio"})

DEPEND_TAGS = ("depend", "exec_depend", "build_depend", "build_export_depend",
               "buildtool_depend", "test_depend", "doc_depend")
RUN_TAGS = ("depend", "exec_depend")


# ----------------------------------------------------------------------------
# Helpers: package.xml, setup.py, imports
# ----------------------------------------------------------------------------
def package_xml():
    return ET.parse(REPO / "package.xml").getroot()


def depends(root, tags=DEPEND_TAGS) -> dict[str, set[str]]:
    return {tag: {e.text.strip() for e in root.findall(tag)} for tag in tags}


def setup_arguments() -> dict:
    """What setup.py passes to setup(), read the way colcon reads it (run_setup,
    stopped before any command runs), in a child process in the package folder."""
    code = ("import json, setuptools\n"
            "from distutils.core import run_setup\n"
            "d = run_setup('setup.py', stop_after='init')\n"
            "print(json.dumps({'name': d.get_name(), 'version': d.get_version(),\n"
            "  'tests_require': list(getattr(d, 'tests_require', None) or []),\n"
            "  'extras_require': {k: list(v) for k, v in (d.extras_require or {}).items()},\n"
            "  'data_files': [[t, list(f)] for t, f in d.data_files],\n"
            "  'entry_points': d.entry_points}))\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def top_level_imports(source: str, filename: str = "<src>") -> set[str]:
    """Top-level names of every absolute import in ``source`` (at module level or
    inside functions), plus ``importlib.import_module('literal')`` calls and the
    packages of ROS type names written as ``pkg/msg/Type`` or ``pkg/srv/Type``."""
    tree = ast.parse(source, filename)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module" \
                and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str) and not node.args[0].value.startswith("."):
            names.add(node.args[0].value.split(".")[0])
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = re.fullmatch(r"([a-z][a-z0-9_]*)/(msg|srv|action)/[A-Z]\w*", node.value)
            if m:
                names.add(m.group(1))
    return names


#: Modules of the test folder itself (conftest and test helpers), imported by the tests.
TEST_MODULES = frozenset(p.stem for p in HERE.glob("*.py"))


def third_party(names: set[str]) -> set[str]:
    return {n for n in names
            if n not in sys.stdlib_module_names and n not in ("muscle_ros", "__future__")
            and n not in TEST_MODULES}


def imports_under(folder: pathlib.Path) -> dict[str, set[str]]:
    """Third-party import name -> the files (relative to the repository) that import it."""
    out: dict[str, set[str]] = {}
    for path in sorted(folder.rglob("*.py")):
        for name in third_party(top_level_imports(path.read_text(encoding="utf-8"), str(path))):
            out.setdefault(name, set()).add(str(path.relative_to(REPO)))
    return out


def undeclared(imports: dict[str, set[str]], declared: set[str]) -> list[str]:
    """One line per import whose key is unknown or not among ``declared``."""
    problems = []
    for name, files in sorted(imports.items()):
        key = IMPORT_KEYS.get(name)
        where = ", ".join(sorted(files))
        if key is None:
            problems.append(f"{name} (imported in {where}): no rosdep key known for it")
        elif key not in declared:
            problems.append(f"{name} (imported in {where}): package.xml does not declare {key}")
    return problems


# ----------------------------------------------------------------------------
# package.xml
# ----------------------------------------------------------------------------
def test_package_xml_is_format_3_and_matches_setup_py():
    root = package_xml()
    assert root.tag == "package" and root.get("format") == "3"
    args = setup_arguments()
    assert root.findtext("name") == args["name"] == "muscle_ros"
    assert root.findtext("version") == args["version"]
    assert (REPO / "resource" / "muscle_ros").is_file()       # the ament index marker
    assert root.find("export/build_type").text == "ament_python"
    assert [m.get("email") for m in root.findall("maintainer")]
    assert root.findtext("description").strip()


def test_license_is_the_apache_2_text_package_xml_names():
    (lic,) = package_xml().findall("license")
    assert lic.text == "Apache-2.0"
    assert lic.get("file") == "LICENSE"
    text = (REPO / "LICENSE").read_bytes()
    # the SHA-256 of https://www.apache.org/licenses/LICENSE-2.0.txt
    assert hashlib.sha256(text).hexdigest() == \
        "cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30"


def test_urls_have_known_types_and_resolve():
    urls = package_xml().findall("url")
    assert urls, "package.xml has no <url>"
    types = [u.get("type", "website") for u in urls]
    assert set(types) <= {"website", "repository", "bugtracker"}
    assert "website" in types
    installed = {f for _, files in setup_arguments()["data_files"] for f in files}
    for url in urls:
        target = url.text.strip()
        if re.match(r"https?://", target):
            continue
        # a reference relative to package.xml: a file next to it, installed with it
        assert (REPO / target).is_file(), target
        assert target in installed, f"{target} is not installed next to package.xml"


def test_every_dependency_is_a_key_rosdep_resolves():
    deps = depends(package_xml())
    unknown = sorted((tag, key) for tag, keys in deps.items() for key in keys
                     if key not in KNOWN_KEYS)
    assert unknown == [], f"not a ROS package nor a rosdep key: {unknown}"
    every = [e.text.strip() for tag in DEPEND_TAGS for e in package_xml().findall(tag)]
    assert len(every) == len(set(every)), "a key is declared twice"


def test_the_key_list_rejects_what_rosdep_does_not_know():
    """The key that broke rosdep install is not in the list this test trusts."""
    assert "python3-mcap-pip" not in KNOWN_KEYS
    assert "mcap-ros2-support" in KNOWN_KEYS


def optional_peers(args) -> set[str]:
    """Import names of setup.py's ``peers`` extra: packages only comparison scripts import
    (inside ``try: ... except ImportError``), never dependencies, so not in package.xml."""
    # a distribution's import name: "myo-sim" installs myo_sim
    return {re.split(r" |<|=|>|!|\[", d)[0].replace("-", "_")
            for d in args["extras_require"].get("peers", [])}


def test_every_import_of_the_package_and_its_launch_file_is_declared_to_run():
    run = set().union(*depends(package_xml(), RUN_TAGS).values())
    imports = imports_under(REPO / "muscle_ros")
    for name, files in imports_under(REPO / "launch").items():
        imports.setdefault(name, set()).update(files)
    assert {"numpy", "rclpy", "geometry_msgs", "launch_ros"} <= set(imports)   # the scan works
    peers = optional_peers(setup_arguments())
    for name in peers & set(imports):               # a peer is imported only where guarded
        for f in imports[name]:
            assert "except ImportError" in (REPO / f).read_text(encoding="utf-8"), (name, f)
    assert undeclared({n: f for n, f in imports.items()
                       if n not in peers and n not in PIP_ONLY}, run) == []


def test_pip_only_imports_are_pinned_and_explained():
    """What has no rosdep key is pinned in requirements.txt and named in a package.xml
    comment."""
    pinned = {line.split("==")[0].strip().lower()
              for line in (REPO / "requirements.txt").read_text(encoding="utf-8").splitlines()
              if "==" in line and not line.lstrip().startswith("#")}
    comments = " ".join(re.findall(r"<!--(.*?)-->", (REPO / "package.xml").read_text(
        encoding="utf-8"), re.S))
    for name in PIP_ONLY:
        assert name not in IMPORT_KEYS and name not in KNOWN_KEYS
        assert name in pinned, f"{name} is not pinned in requirements.txt"
        assert name in comments and "no key" in comments, f"package.xml does not explain {name}"


def test_every_import_of_the_tests_is_declared():
    declared = set().union(*depends(package_xml()).values())
    imports = imports_under(HERE)
    assert {"pytest", "hypothesis", "mcap_ros2"} <= set(imports)
    assert undeclared({k: v for k, v in imports.items() if k not in PIP_ONLY}, declared) == []


def test_the_import_scan_finds_what_it_must():
    src = ("import os, numpy as np\n"
           "from geometry_msgs.msg import Point\n"
           "from . import sibling\n"
           "from muscle_ros.model import Scene\n"
           "def f():\n"
           "    import trimesh.exchange\n"
           "    importlib.import_module('bvhio')\n"
           "    return 'nav_msgs/msg/Odometry'\n")
    found = third_party(top_level_imports(src))
    assert found == {"numpy", "geometry_msgs", "trimesh", "bvhio", "nav_msgs"}
    problems = undeclared({n: {"x.py"} for n in found}, {"python3-numpy"})
    assert problems == [
        "bvhio (imported in x.py): no rosdep key known for it",
        "geometry_msgs (imported in x.py): package.xml does not declare geometry_msgs",
        "nav_msgs (imported in x.py): no rosdep key known for it",
        "trimesh (imported in x.py): package.xml does not declare python3-trimesh-pip",
    ]


# ----------------------------------------------------------------------------
# setup.py / setup.cfg: what colcon needs
# ----------------------------------------------------------------------------
def _has_test_dependency(args: dict, name: str) -> bool:
    """colcon's rule (colcon-core, task/python/test): the name, before any version
    specifier, among tests_require or extras_require['test']."""
    deps = list(args["tests_require"]) + list(args["extras_require"].get("test", []))
    return any(re.split(r" |<|=|>|!", d)[0] == name for d in deps)


def test_setup_py_declares_pytest_as_colcon_looks_for_it():
    args = setup_arguments()
    assert _has_test_dependency(args, "pytest")
    assert "pytest" in args["tests_require"]                 # Jazzy's ament_python template
    assert "pytest" in args["extras_require"]["test"]         # newer setuptools / colcon
    assert not _has_test_dependency({"tests_require": ["pytest-cov"], "extras_require": {}},
                                    "pytest")


def test_setup_cfg_installs_executables_where_ros2_run_looks():
    import configparser
    cfg = configparser.ConfigParser()
    cfg.read(REPO / "setup.cfg")
    assert cfg["install"]["install_scripts"] == "$base/lib/muscle_ros"
    assert cfg["develop"]["script_dir"] == "$base/lib/muscle_ros"
    assert cfg["tool:pytest"]["testpaths"].split() == ["test"]


def test_python_m_pytest_from_the_package_folder_collects_the_suite(tmp_path):
    """What colcon test runs: ``python -m pytest`` with the package folder as working
    directory (setup.cfg's testpaths then names test/)."""
    import os
    # without the options of the run this test is part of (colcon passes its
    # junit-xml path and --pytest-args through PYTEST_ADDOPTS)
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_ADDOPTS"}
    res = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                          "-p", "no:cacheprovider"],
                         cwd=REPO, capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    collected = [line for line in res.stdout.splitlines() if "::" in line]
    assert any(line.startswith("test/test_packaging.py::") for line in collected)
    files = {line.split("::")[0] for line in collected}
    assert files == {str(p.relative_to(REPO)) for p in HERE.glob("test_*.py")}


def test_data_files_install_launch_rviz_and_config():
    args = setup_arguments()
    installed = {}
    for target, files in args["data_files"]:
        for f in files:
            installed[f] = target
    expect = {
        "package.xml": "share/muscle_ros",
        "LICENSE": "share/muscle_ros",
        "launch/muscle_node.launch.py": "share/muscle_ros/launch",
        "rviz/muscle_ros.rviz": "share/muscle_ros/rviz",
        "config/muscle_node.yaml": "share/muscle_ros/config",
        "config/arm.yaml": "share/muscle_ros/config",
        "config/foxglove_layout.json": "share/muscle_ros/config",
    }
    for pattern in ("config/*.xml", "config/*.yaml", "config/*.json", "launch/*.py",
                    "rviz/*.rviz"):
        for path in REPO.glob(pattern):
            expect[str(path.relative_to(REPO))] = "share/muscle_ros/" + path.parent.name
    assert {f: installed.get(f) for f in expect} == expect


# ----------------------------------------------------------------------------
# The launch file, by static analysis
# ----------------------------------------------------------------------------
class LaunchFile:
    """What the launch file names, read from its syntax tree."""

    def __init__(self, path: pathlib.Path):
        self.source = path.read_text(encoding="utf-8")
        compile(self.source, str(path), "exec")
        self.tree = ast.parse(self.source, str(path))
        self.calls = [n for n in ast.walk(self.tree) if isinstance(n, ast.Call)]
        # module- and function-level names bound to FindPackageShare("pkg")
        self.share_names = {}
        for node in ast.walk(self.tree):
            if isinstance(node, ast.Assign) and len(node.targets) == 1 \
                    and isinstance(node.targets[0], ast.Name) and self._share_of(node.value):
                self.share_names[node.targets[0].id] = self._share_of(node.value)

    @staticmethod
    def name(call) -> str:
        f = call.func
        return f.id if isinstance(f, ast.Name) else getattr(f, "attr", "")

    @staticmethod
    def kw(call, key):
        return next((k.value for k in call.keywords if k.arg == key), None)

    @staticmethod
    def const(node):
        assert isinstance(node, ast.Constant), ast.unparse(node)
        return node.value

    def _share_of(self, node):
        if isinstance(node, ast.Call) and self.name(node) == "FindPackageShare":
            return self.const(node.args[0])
        return None

    def named(self, fn: str):
        return [c for c in self.calls if self.name(c) == fn]

    def nodes(self):
        return self.named("Node")

    def launch_configurations(self) -> set[str]:
        return {self.const(c.args[0]) for c in self.named("LaunchConfiguration")}

    def arguments(self) -> dict[str, object]:
        out = {}
        for c in self.named("DeclareLaunchArgument"):
            out[self.const(c.args[0])] = self.kw(c, "default_value")
        return out

    def share_paths(self) -> list[tuple[str, str]]:
        """(package, relative path) of every PathJoinSubstitution([share, 'a', 'b'])."""
        out = []
        for c in self.named("PathJoinSubstitution"):
            first, *rest = c.args[0].elts
            pkg = self._share_of(first) or (self.share_names.get(first.id)
                                            if isinstance(first, ast.Name) else None)
            assert pkg, ast.unparse(c)
            out.append((pkg, "/".join(self.const(e) for e in rest)))
        return out

    def parameter_keys(self, node_call) -> set[str]:
        """Keys of the dictionaries in the Node's parameters=[...]."""
        params = self.kw(node_call, "parameters")
        if params is None:
            return set()
        keys = set()
        for item in params.elts:
            if isinstance(item, ast.Dict):
                keys.update(self.const(k) for k in item.keys)
        return keys


@pytest.fixture(scope="module")
def launch_file():
    return LaunchFile(LAUNCH)


def test_launch_file_imports_only_launch_and_launch_ros(launch_file):
    assert third_party(top_level_imports(launch_file.source)) == {"launch", "launch_ros"}
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
               for n in launch_file.tree.body)


def test_launch_file_names_real_packages_and_executables(launch_file):
    args = setup_arguments()
    scripts = {s.split("=")[0].strip() for s in args["entry_points"]["console_scripts"]}
    assert "muscle_node" in scripts
    # robot_state_publisher installs lib/robot_state_publisher/robot_state_publisher,
    # rviz2 lib/rviz2/rviz2 (their Jazzy releases)
    real = {("muscle_ros", "muscle_node"), ("robot_state_publisher", "robot_state_publisher"),
            ("rviz2", "rviz2")}
    named = {(launch_file.const(launch_file.kw(n, "package")),
              launch_file.const(launch_file.kw(n, "executable"))) for n in launch_file.nodes()}
    assert named == real
    exec_deps = set().union(*depends(package_xml(), RUN_TAGS).values())
    packages = {p for p, _ in named} | {p for p, _ in launch_file.share_paths()}
    assert packages - {"muscle_ros"} <= exec_deps
    assert {"launch", "launch_ros", "ros2launch"} <= exec_deps


def test_launch_file_points_at_files_that_are_installed(launch_file):
    installed = {}
    for target, files in setup_arguments()["data_files"]:
        for f in files:
            installed[f] = target
    paths = launch_file.share_paths()
    assert ("muscle_ros", "config/muscle_node.yaml") in paths
    assert ("muscle_ros", "rviz/muscle_ros.rviz") in paths
    for pkg, rel in paths:
        assert pkg == "muscle_ros"
        assert (REPO / rel).is_file(), rel
        assert installed.get(rel) == "share/muscle_ros/" + str(pathlib.PurePosixPath(rel).parent)


def test_launch_arguments_are_declared_and_used(launch_file):
    declared = launch_file.arguments()
    assert {"scene_file", "use_sim_time", "robot_state_publisher", "urdf_file", "rviz",
            "rviz_config", "params_file"} <= set(declared)
    assert launch_file.launch_configurations() == set(declared)
    for flag in ("use_sim_time", "robot_state_publisher", "rviz"):
        assert launch_file.const(declared[flag]) == "false"
    assert launch_file.const(declared["scene_file"]) == ""      # the bundled scene


def test_launch_file_sets_only_parameters_the_nodes_declare(launch_file):
    from muscle_ros.ros.node import NODE_NAME, PARAMETERS
    # every node has use_sim_time; robot_state_publisher's (Jazzy) parameters
    known = {
        "muscle_ros": set(PARAMETERS) | {"use_sim_time"},
        "robot_state_publisher": {"robot_description", "publish_frequency", "ignore_timestamp",
                                  "frame_prefix", "use_sim_time"},
        "rviz2": {"use_sim_time"},
    }
    for node in launch_file.nodes():
        pkg = launch_file.const(launch_file.kw(node, "package"))
        keys = launch_file.parameter_keys(node)
        assert keys <= known[pkg], (pkg, keys - known[pkg])
        assert "use_sim_time" in keys, pkg
    (muscle,) = [n for n in launch_file.nodes()
                 if launch_file.const(launch_file.kw(n, "package")) == "muscle_ros"]
    assert launch_file.parameter_keys(muscle) == {"scene_file", "use_sim_time"}
    # the parameter file it loads is written for this node name and its parameters
    assert launch_file.const(launch_file.kw(muscle, "name")) == NODE_NAME
    doc = yaml.safe_load((REPO / "config" / "muscle_node.yaml").read_text(encoding="utf-8"))
    assert list(doc) == [NODE_NAME]
    from muscle_ros.ros.robot_description import PARAMETER as ROBOT_DESCRIPTION
    assert set(doc[NODE_NAME]["ros__parameters"]) - {"qos_overrides"} \
        <= set(PARAMETERS) | {ROBOT_DESCRIPTION}


def test_the_launch_analysis_rejects_an_unknown_parameter(tmp_path):
    from muscle_ros.ros.node import PARAMETERS
    bad = tmp_path / "bad.launch.py"
    bad.write_text(LAUNCH.read_text(encoding="utf-8").replace(
        '"scene_file": ParameterValue', '"scene_fiel": ParameterValue'), encoding="utf-8")
    lf = LaunchFile(bad)
    (muscle,) = [n for n in lf.nodes() if lf.const(lf.kw(n, "package")) == "muscle_ros"]
    assert lf.parameter_keys(muscle) - set(PARAMETERS) - {"use_sim_time"} == {"scene_fiel"}


# ----------------------------------------------------------------------------
# RViz config and Foxglove layout
# ----------------------------------------------------------------------------
def rviz_displays(doc) -> dict[str, dict]:
    """Class -> display, with nested groups flattened."""
    out = {}

    def walk(displays):
        for d in displays:
            if d["Class"] == "rviz_common/Group":
                walk(d.get("Displays", []))
            else:
                assert d["Class"] not in out, f"two {d['Class']} displays"
                out[d["Class"]] = d

    walk(doc["Visualization Manager"]["Displays"])
    return out


@pytest.fixture(scope="module")
def rviz_doc():
    return yaml.safe_load(RVIZ.read_text(encoding="utf-8"))


def test_rviz_fixed_frame_is_the_bundled_scene_frame(rviz_doc):
    from muscle_ros.io.scene_file import load_scene_file
    from muscle_ros.scene import bundled_scene_path
    frame = load_scene_file(bundled_scene_path()).frame_id
    assert frame == "world"
    assert rviz_doc["Visualization Manager"]["Global Options"]["Fixed Frame"] == frame


def test_rviz_displays_and_their_qos(rviz_doc):
    displays = rviz_displays(rviz_doc)
    array = displays["rviz_default_plugins/MarkerArray"]
    assert array["Topic"]["Value"] == "/muscle_markers_array"
    assert array["Topic"]["Durability Policy"] == "Transient Local"
    assert array["Topic"]["Reliability Policy"] == "Reliable"
    assert array["Enabled"] is True
    marker = displays["rviz_default_plugins/Marker"]
    assert marker["Topic"]["Value"] == "/muscle_markers"
    assert marker["Topic"]["Reliability Policy"] == "Reliable"
    assert marker["Topic"]["Durability Policy"] == "Volatile"
    robot = displays["rviz_default_plugins/RobotModel"]
    assert robot["Description Source"] == "Topic"
    assert robot["Description Topic"]["Value"] == "/robot_description"
    assert robot["Description Topic"]["Durability Policy"] == "Transient Local"
    for d in displays.values():
        assert d["Value"] == d["Enabled"]          # RViz stores the check box twice


def test_foxglove_layout_names_our_topics():
    doc = json.loads(FOXGLOVE.read_text(encoding="utf-8"))
    panels = doc["configById"]
    (three_d,) = [v for k, v in panels.items() if k.startswith("3D!")]
    assert set(three_d["topics"]) == {"/muscle_markers", "/muscle_markers_array"}
    assert three_d["followTf"] == "world"
    (plot,) = [v for k, v in panels.items() if k.startswith("Plot!")]
    assert plot["paths"] and all(p["value"].startswith("/muscle_diagnostics.") for p in plot["paths"])
    # every panel of the layout tree is configured
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(doc["layout"])) == sorted(panels)


PLOT_PATH = re.compile(r'(/\w+)\.status\[:\]\{name=="([^"]+)"\}\.values\[:\]\{key=="(\w+)"\}\.value')


def test_the_node_publishes_what_rviz_and_foxglove_subscribe_to(ros):
    """The node on the bundled arm scene: its topics, their QoS, the status names and
    keys the Foxglove plot reads."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from muscle_ros.ros.node import load_scene
    # compile the kernels here first (tens of seconds without numba's disk cache, as
    # in a fresh build tree), not inside the node's first callback
    scene, _ = load_scene()
    scene.update({"elbow_flexion": 0.5}, 0.0, meshes=True)
    node = ros.start_muscle_node(scene_yaml=None)
    probe = ros.probe
    from conftest import wait_for

    def info(topic):
        assert wait_for(lambda: any(i.node_name == node.get_name()
                                    for i in probe.get_publishers_info_by_topic(topic))), topic
        (i,) = [i for i in probe.get_publishers_info_by_topic(topic)
                if i.node_name == node.get_name()]
        return i.qos_profile

    reliability = {ReliabilityPolicy.RELIABLE: "Reliable",
                   ReliabilityPolicy.BEST_EFFORT: "Best Effort"}
    durability = {DurabilityPolicy.TRANSIENT_LOCAL: "Transient Local",
                  DurabilityPolicy.VOLATILE: "Volatile"}
    displays = rviz_displays(yaml.safe_load(RVIZ.read_text(encoding="utf-8")))
    for cls in ("rviz_default_plugins/MarkerArray", "rviz_default_plugins/Marker"):
        topic = displays[cls]["Topic"]
        qos = info(topic["Value"])
        assert reliability[qos.reliability] == topic["Reliability Policy"], cls
        assert durability[qos.durability] == topic["Durability Policy"], cls

    diags = ros.listen_diagnostics()
    ros.wait_connected(node, markers=False)
    ros.send(diags, {"elbow_flexion": 0.5}, t=1.0)
    (arr, *_) = [a for a in diags.snapshot() if (a.header.stamp.sec, a.header.stamp.nanosec) == (1, 0)]
    published = {s.name: {kv.key: kv.value for kv in s.values} for s in arr.status}
    plot = next(v for k, v in json.loads(FOXGLOVE.read_text(encoding="utf-8"))["configById"].items()
                if k.startswith("Plot!"))
    for path in plot["paths"]:
        m = PLOT_PATH.fullmatch(path["value"])
        assert m, path["value"]
        topic, status, key = m.groups()
        assert topic == "/muscle_diagnostics"
        assert status in published, (status, sorted(published))
        float(published[status][key])          # a number as a string: the Plot reads it
