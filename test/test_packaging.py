"""The packages under src/ are both ament_python ROS 2 packages and ordinary pip packages (design section 2).

Static checks read each package's package.xml, setup.py and setup.cfg and compare them with each other,
with the package's own imports and with the pins of the root pyproject.toml. The colcon check builds a
copy of src/ with the PyPI colcon in this venv (no system ROS) and inspects the install tree the way a
ROS user would use it.
"""

from __future__ import annotations

import ast
import configparser
import contextlib
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
EXPECTED_PACKAGES = {"uuv_common", "uuv_plant", "uuv_observer", "uuv_controller", "uuv_reference", "uuv_sim"}
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file() or (p / "setup.py").is_file())
CONSOLE_SCRIPTS = {"uuv_sim": {"uuv-sim": "uuv_sim.cli:sim_main", "uuv-bag": "uuv_sim.cli:bag_main"}}

# pip distribution (normalized) -> the rosdep key its package.xml must declare.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "pydantic": "python3-pydantic",
    "pyyaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "rosbags": "python3-rosbags-pip",
    "distributed": "python3-distributed",
}


def normalize(name: str) -> str:
    """PEP 503 name normalization."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_name(requirement: str) -> str:
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert match, f"cannot parse requirement {requirement!r}"
    return normalize(match.group(1))


@dataclass(frozen=True)
class PackageXml:
    name: str
    format: str
    build_type: str | None
    depends: frozenset[str]  # exec_depend + depend


@dataclass(frozen=True)
class SetupPy:
    name: str
    install_requires: tuple[str, ...]
    console_scripts: dict[str, str]
    data_files: tuple[tuple[str, tuple[str, ...]], ...]
    package_data: dict[str, tuple[str, ...]]


def read_package_xml(pkg: str) -> PackageXml:
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    assert root.tag == "package", f"{pkg}/package.xml: root element is <{root.tag}>, not <package>"
    name = root.findtext("name")
    assert name, f"{pkg}/package.xml has no <name>"
    depends = {e.text.strip() for tag in ("exec_depend", "depend") for e in root.findall(tag) if e.text}
    return PackageXml(
        name=name.strip(),
        format=root.get("format", "1"),
        build_type=root.findtext("export/build_type"),
        depends=frozenset(depends),
    )


def read_setup_py(pkg: str) -> SetupPy:
    """Evaluate the literal parts of setup.py's setup(...) call, resolving module-level constants."""
    tree = ast.parse((SRC / pkg / "setup.py").read_text(), filename=f"{pkg}/setup.py")
    constants: dict[str, object] = {}
    call: ast.Call | None = None
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            with contextlib.suppress(ValueError):
                constants[node.targets[0].id] = ast.literal_eval(node.value)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "setup":
            call = node
    assert call is not None, f"{pkg}/setup.py does not call setup(...)"

    def value(node: ast.expr) -> object:
        # Substitute known constants, then evaluate what is left as a literal ("resource/" + name too).
        class Substitute(ast.NodeTransformer):
            def visit_Name(self, n: ast.Name) -> ast.AST:
                if n.id in constants:
                    return ast.copy_location(ast.Constant(constants[n.id]), n)
                return n

        expr = ast.fix_missing_locations(Substitute().visit(ast.Expression(body=node)))
        return eval(compile(expr, f"{pkg}/setup.py", "eval"), {"__builtins__": {}}, {})

    kwargs = {kw.arg: kw.value for kw in call.keywords if kw.arg}
    entry_points = value(kwargs["entry_points"]) if "entry_points" in kwargs else {}
    assert isinstance(entry_points, dict)
    scripts = {}
    for line in entry_points.get("console_scripts", []):
        left, _, right = line.partition("=")
        scripts[left.strip()] = right.strip()
    data_files = value(kwargs["data_files"]) if "data_files" in kwargs else []
    requires = value(kwargs["install_requires"]) if "install_requires" in kwargs else []
    assert isinstance(requires, list)
    package_data = value(kwargs["package_data"]) if "package_data" in kwargs else {}
    assert isinstance(data_files, list)
    assert isinstance(package_data, dict)
    return SetupPy(
        name=str(value(kwargs["name"])),
        install_requires=tuple(str(r) for r in requires),
        console_scripts=scripts,
        data_files=tuple((d, tuple(f)) for d, f in data_files),
        package_data={k: tuple(v) for k, v in package_data.items()},
    )


def third_party_imports(pkg: str) -> dict[str, set[str]]:
    """Top-level modules imported (absolutely) by the package's own code -> the files importing them."""
    found: dict[str, set[str]] = {}
    for path in sorted((SRC / pkg / pkg).rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.partition(".")[0]
                if top in sys.stdlib_module_names or top == "__future__" or top == pkg:
                    continue
                found.setdefault(top, set()).add(str(path.relative_to(SRC)))
    return found


def test_the_six_packages_are_there() -> None:
    assert set(PACKAGES) == EXPECTED_PACKAGES


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_is_format_3_ament_python_named_as_its_folder(pkg: str) -> None:
    xml = read_package_xml(pkg)
    assert xml.format == "3", f"{pkg}/package.xml is format {xml.format}, not 3"
    assert xml.name == pkg, f"{pkg}/package.xml names itself {xml.name!r}"
    assert xml.build_type == "ament_python", f"{pkg}/package.xml: build_type {xml.build_type!r}"
    assert read_setup_py(pkg).name == pkg, f"{pkg}/setup.py: name differs from the folder"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_ament_python_layout(pkg: str) -> None:
    base = SRC / pkg
    marker = base / "resource" / pkg
    assert marker.is_file(), f"missing ament resource marker {marker.relative_to(ROOT)}"
    assert (base / pkg / "__init__.py").is_file(), f"{pkg}/{pkg}/__init__.py missing"
    assert (base / pkg / "py.typed").is_file(), f"{pkg}/{pkg}/py.typed missing"

    setup = read_setup_py(pkg)
    data = dict(setup.data_files)
    assert data.get("share/ament_index/resource_index/packages") == (f"resource/{pkg}",)
    assert "package.xml" in data.get(f"share/{pkg}", ())
    assert "py.typed" in setup.package_data.get(pkg, ()), f"{pkg}/setup.py does not install py.typed"

    cfg = configparser.ConfigParser()
    cfg.read(base / "setup.cfg")
    assert cfg.get("develop", "script_dir", fallback=None) == f"$base/lib/{pkg}"
    assert cfg.get("install", "install_scripts", fallback=None) == f"$base/lib/{pkg}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_declared_dependencies_cover_the_imports(pkg: str) -> None:
    """Every third-party import is declared: pip deps in install_requires, ROS packages in package.xml."""
    xml = read_package_xml(pkg)
    required = {requirement_name(r) for r in read_setup_py(pkg).install_requires}
    module_to_dists = importlib.metadata.packages_distributions()
    missing = []
    for module, files in sorted(third_party_imports(pkg).items()):
        if module in EXPECTED_PACKAGES:
            ok = normalize(module) in required and module in xml.depends
        elif module in xml.depends:  # a ROS package (rclpy, geometry_msgs, ...): its module has its name
            ok = True
        else:
            dists = {normalize(d) for d in module_to_dists.get(module, [])}
            ok = bool(dists & required)
        if not ok:
            missing.append(f"{module} (imported by {', '.join(sorted(files))})")
    assert not missing, f"{pkg}: imports not declared in setup.py install_requires / package.xml: {missing}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_setup_py_and_package_xml_declare_the_same_dependencies(pkg: str) -> None:
    xml = read_package_xml(pkg)
    required = {requirement_name(r) for r in read_setup_py(pkg).install_requires}
    internal_pip = {r for r in required if r.replace("-", "_") in EXPECTED_PACKAGES}
    internal_xml = {normalize(d) for d in xml.depends if d in EXPECTED_PACKAGES}
    assert internal_pip == internal_xml, f"{pkg}: workspace deps differ between setup.py and package.xml"
    for dist in sorted(required - internal_pip):
        assert dist in ROSDEP_KEYS, f"{pkg}: no rosdep key known for pip dependency {dist!r}; add it to ROSDEP_KEYS"
        assert ROSDEP_KEYS[dist] in xml.depends, f"{pkg}: package.xml lacks <exec_depend>{ROSDEP_KEYS[dist]}"
    python_keys = {d for d in xml.depends if d.startswith("python3-")}
    extra = python_keys - {ROSDEP_KEYS[d] for d in required if d in ROSDEP_KEYS}
    assert not extra, f"{pkg}: package.xml declares {sorted(extra)} that setup.py does not require"


def test_root_pyproject_pins_every_dependency_exactly() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pinned = {}
    for req in project["dependencies"] + [r for extra in project["optional-dependencies"].values() for r in extra]:
        exact = re.fullmatch(r"[A-Za-z0-9._-]+(\[[A-Za-z0-9,._-]+\])?==[0-9][A-Za-z0-9.+!-]*", req.replace(" ", ""))
        assert exact, f"root pyproject.toml: {req!r} is not an exact pin"
        pinned[requirement_name(req)] = req
    for pkg in PACKAGES:
        for req in read_setup_py(pkg).install_requires:
            name = requirement_name(req)
            if name.replace("-", "_") not in EXPECTED_PACKAGES:
                assert name in pinned, f"{pkg} needs {req!r} but the root pyproject.toml does not pin it"
    for extra in ("test",):
        assert extra in project["optional-dependencies"]


# --- colcon ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ColconBuild:
    workspace: Path
    install: Path
    returncode: int
    output: str


def site_packages(prefix: Path) -> Path:
    return prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"


@pytest.fixture(scope="module")
def colcon_build(tmp_path_factory: pytest.TempPathFactory) -> ColconBuild:
    """`colcon build` of a copy of src/, with colcon from PyPI and no ROS underlay sourced."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(
        SRC,
        ws / "src",
        ignore=shutil.ignore_patterns("*.egg-info", "__pycache__", "build", "install", "log", ".*_cache"),
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COLCON_", "AMENT_", "CMAKE_PREFIX_PATH"))}
    # No system ROS here: nothing is sourced, so AMENT_PREFIX_PATH is unset and colcon resolves only the
    # workspace's own packages (rclpy, geometry_msgs, python3-* stay unresolved external deps, which
    # colcon ignores when building).
    env["COLCON_HOME"] = str(ws / ".colcon")  # no user defaults / mixins
    cmd = [sys.executable, "-m", "colcon", "--log-base", str(ws / "log"), "build", "--base-paths", "src"]
    proc = subprocess.run(
        cmd, cwd=ws, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=600, check=False
    )
    return ColconBuild(ws, ws / "install", proc.returncode, proc.stdout + proc.stderr)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_colcon_build_succeeds(colcon_build: ColconBuild) -> None:
    assert colcon_build.returncode == 0, f"colcon build failed:\n{colcon_build.output[-6000:]}"
    for pkg in sorted(EXPECTED_PACKAGES):
        assert f"Finished <<< {pkg}" in colcon_build.output, f"{pkg} not built:\n{colcon_build.output[-3000:]}"


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("pkg", sorted(EXPECTED_PACKAGES))
def test_colcon_installs_the_ament_index_marker_and_package_xml(colcon_build: ColconBuild, pkg: str) -> None:
    assert colcon_build.returncode == 0, "colcon build failed (see test_colcon_build_succeeds)"
    prefix = colcon_build.install / pkg
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()
    installed_xml = prefix / "share" / pkg / "package.xml"
    assert installed_xml.read_bytes() == (SRC / pkg / "package.xml").read_bytes()
    assert (site_packages(prefix) / pkg / "__init__.py").is_file()
    assert (site_packages(prefix) / pkg / "py.typed").is_file()


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize(("script", "target"), sorted(CONSOLE_SCRIPTS["uuv_sim"].items()))
def test_colcon_installs_the_console_scripts(colcon_build: ColconBuild, script: str, target: str) -> None:
    assert colcon_build.returncode == 0, "colcon build failed (see test_colcon_build_succeeds)"
    prefix = colcon_build.install / "uuv_sim"
    # ament_python puts executables in lib/<pkg>/, where `ros2 run uuv_sim uuv-sim` looks for them.
    exe = prefix / "lib" / "uuv_sim" / script
    assert exe.is_file(), f"{exe} missing; lib/uuv_sim has {sorted(p.name for p in exe.parent.glob('*'))}"
    assert os.access(exe, os.X_OK)
    assert exe.read_text().startswith("#!"), f"{exe} has no shebang"

    [dist] = importlib.metadata.distributions(name="uuv_sim", path=[str(site_packages(prefix))])
    entry_points = {ep.name: ep.value for ep in dist.entry_points.select(group="console_scripts")}
    assert entry_points.get(script) == target

    # Run it as a ROS user would, with only the colcon install tree on the Python path: once the CLI
    # module exists `--help` must work; until then the script must at least fail on exactly that module.
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(site_packages(colcon_build.install / p)) for p in EXPECTED_PACKAGES)
    proc = subprocess.run(
        [str(exe), "--help"], env=env, capture_output=True, text=True, timeout=120, check=False,
        stdin=subprocess.DEVNULL,
    )
    module, _, _function = target.partition(":")
    if (SRC / "uuv_sim" / (module.replace(".", "/") + ".py")).is_file():
        assert proc.returncode == 0, f"{script} --help failed:\n{proc.stdout}\n{proc.stderr}"
        assert "usage" in proc.stdout.lower()
    else:
        assert proc.returncode != 0
        assert f"No module named '{module}'" in proc.stderr, proc.stderr


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_sourced_install_tree_finds_every_package(colcon_build: ColconBuild) -> None:
    """`. install/setup.sh` puts all six on AMENT_PREFIX_PATH and PYTHONPATH, from the install tree.

    (colcon-core generates only the POSIX sh scripts; setup.bash comes with the colcon-bash extension.)
    """
    assert colcon_build.returncode == 0, "colcon build failed (see test_colcon_build_succeeds)"
    probe = (
        "import importlib, json\n"
        "from ament_index_python.packages import get_packages_with_prefixes\n"
        f"pkgs = {sorted(EXPECTED_PACKAGES)!r}\n"
        "print(json.dumps({'index': sorted(set(get_packages_with_prefixes()) & set(pkgs)),"
        " 'files': [importlib.import_module(p).__file__ for p in pkgs]}))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COLCON_", "AMENT_"))}
    script = f'. install/setup.sh && exec "{sys.executable}" -c "$PROBE"'
    proc = subprocess.run(
        ["sh", "-c", script], cwd=colcon_build.workspace, env={**env, "PROBE": probe},
        capture_output=True, text=True, timeout=120, check=False, stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["index"] == sorted(EXPECTED_PACKAGES)
    for path in result["files"]:
        assert Path(path).is_relative_to(colcon_build.install), f"imported {path}, not from the colcon install tree"
