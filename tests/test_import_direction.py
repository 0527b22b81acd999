"""Imports run one way between the package's rooms and `bench/`'s floors (read from the source
with `ast`), every arrow pointing down:

    bench.core <- sim <- bench.data <- bench.runner <- bench.testing <- methods
                                                     <- reports, bench.calibration
    and on top the CLI (`bench/cli/`, `bench/__main__.py`), which may import everything.

* `bench/core/` (the one errors module, atomic writes, hashing, the interface, the registry, ...)
  imports no other room or floor;
* `sim/` imports only `bench/core/`: the simulator shares the one errors and atomic module and
  nothing else of the harness;
* `bench/data/` imports `bench/core/` and `sim/`; `bench/runner/` those and `bench/data/`;
* `bench/testing/` (the sampler contract), `bench/calibration/` and `reports/` import the floors
  below the runner's top, the runner included, and nothing beside them;
* a method imports the floors below it and `bench/testing/` (whose contract `methods/api.py`
  re-exports), no other method (`methods/common/` and `methods/api.py` are shared), nor the
  CLI, `reports/` or `bench/calibration/`;
* only the CLI imports `methods/` and `reports/`, and it reaches a particular method's commands
  through `grasp_bench.commands` entry points, not by importing it.

Every module of `bench/` belongs to one known floor (`bench/__init__.py` holds only its
docstring), and no module of the package is longer than `MAX_LINES` lines.

And one rule for method authors: a method (every built-in one and `methods/template/`) imports
grasp-bench only through `grasp_bench.methods.api`, its own package aside; `methods/common/`
never imports `api` (which gathers it).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ROOMS = ("bench", "methods", "reports", "sim")
FLOORS = ("core", "data", "runner", "calibration", "testing")  # bench's sub-rooms below the CLI
SHARED_METHOD_MODULES = ("common", "api")  # what every method may import: the shared layer
MAX_LINES = 500

# room -> the rooms below it that it may import (besides itself and `base`, the package's own
# `__init__`); methods and the CLI are handled in `allowed`.
LOWER: dict[str, set[str]] = {
    "base": set(),
    "bench.core": set(),
    "sim": {"bench.core"},
    "bench.data": {"bench.core", "sim"},
    "bench.runner": {"bench.core", "sim", "bench.data"},
}
LOWER["bench.testing"] = LOWER["bench.runner"] | {"bench.runner"}
LOWER["bench.calibration"] = LOWER["bench.runner"] | {"bench.runner"}
LOWER["reports"] = LOWER["bench.runner"] | {"bench.runner"}
METHOD_LOWER = LOWER["bench.testing"] | {"bench.testing"}


def room(module: str) -> str:
    """The room of a dotted module name under `grasp_bench`: base (the package and `bench`'s
    docstring-only `__init__`), sim, bench.core, bench.data, bench.runner, bench.calibration,
    bench.testing, cli, reports, methods (the package itself), methods.common or methods.NAME;
    `bench.?` for a module of `bench/` in no known floor."""
    parts = module.split(".")[1:]
    if not parts or parts[0] not in ROOMS:
        return "base"
    if parts[0] == "bench":
        if len(parts) == 1:
            return "base"
        if parts[1] in ("cli", "__main__"):
            return "cli"
        return f"bench.{parts[1]}" if parts[1] in FLOORS else "bench.?"
    if parts[0] == "methods" and len(parts) > 1:
        return "methods.common" if parts[1] in SHARED_METHOD_MODULES else f"methods.{parts[1]}"
    return parts[0]


def allowed(src: str, dst: str) -> bool:
    """Whether a module of room `src` may import one of room `dst`."""
    if src == dst or dst == "base":
        return True
    if src in LOWER:
        return dst in LOWER[src]
    if src == "cli":
        return dst != "bench.?" and not (dst.startswith("methods.") and dst != "methods.common")
    if src.startswith("methods."):
        return dst in METHOD_LOWER or dst == "methods" or (dst == "methods.common" and src != dst)
    return False


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["grasp_bench", *parts])


def imported(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    """Every `grasp_bench` module a source imports, relative imports resolved, function-level
    imports included."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")[: len(module.split(".")) - node.level + is_package]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
    return {name for name in found if name.startswith("grasp_bench.")}


def violations(root: Path) -> list[str]:
    """'module -> imported (src room -> dst room)' for every import against the direction."""
    out = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).parts
        if rel[0] not in ROOMS and len(rel) > 1:
            continue  # tests/, build folders, virtual environments
        module = module_name(path, root)
        src = room(module)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for name in sorted(imported(tree, module, path.name == "__init__.py")):
            if not allowed(src, room(name)):
                out.append(f"{module} -> {name} ({src} -> {room(name)})")
    return out


def test_imports_run_one_way():
    assert violations(ROOT) == []


def test_the_rooms_are_where_the_check_looks():
    assert all((ROOT / name / "__init__.py").is_file() for name in ROOMS)
    assert all((ROOT / "bench" / name / "__init__.py").is_file() for name in (*FLOORS, "cli"))
    assert len(list((ROOT / "sim").glob("*.py"))) > 5


def test_every_module_of_bench_is_in_a_known_floor():
    """Each module of `bench/` sits in one of its floors or the CLI; the package's own
    `__init__` holds only its docstring (it is `base`, importable from anywhere)."""
    unknown = [module_name(p, ROOT) for p in sorted((ROOT / "bench").rglob("*.py"))
               if room(module_name(p, ROOT)) not in (*(f"bench.{f}" for f in FLOORS), "cli")
               and p != ROOT / "bench" / "__init__.py"]
    assert unknown == []
    tree = ast.parse((ROOT / "bench" / "__init__.py").read_text(encoding="utf-8"))
    assert all(isinstance(node, ast.Expr) for node in tree.body)  # the docstring alone


def test_the_package_keeps_only_its_rooms_at_the_top():
    """The package root holds the rooms, its `__init__` and no other module."""
    assert sorted(p.name for p in ROOT.glob("*.py")) == ["__init__.py"]


def test_no_module_is_longer_than_the_limit():
    """Every module of the package (tests aside) stays at most `MAX_LINES` lines long: a longer
    one is split along its jobs."""
    long = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).parts
        if rel[0] not in ROOMS and len(rel) > 1:
            continue  # tests/, build folders, virtual environments
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_LINES:
            long["/".join(rel)] = lines
    assert long == {}


@pytest.mark.parametrize(
    ("path", "source", "expected"),
    [
        ("sim/x.py", "from grasp_bench.bench.data.acronym import GraspFile",
         "grasp_bench.sim.x -> grasp_bench.bench.data.acronym (sim -> bench.data)"),
        ("sim/x.py", "def f():\n    from ..bench.runner import store",
         "grasp_bench.sim.x -> grasp_bench.bench.runner.store (sim -> bench.runner)"),
        ("bench/cli/toy_cmd.py", "import grasp_bench.methods.graspmf.toy_seam",
         "grasp_bench.bench.cli.toy_cmd -> grasp_bench.methods.graspmf.toy_seam (cli -> methods.graspmf)"),
        ("methods/egf/sampler.py", "from grasp_bench.methods.graspmf import flow",
         "grasp_bench.methods.egf.sampler -> grasp_bench.methods.graspmf (methods.egf -> methods.graspmf)"),
        ("methods/common/x.py", "from grasp_bench.methods.egf.model import EGFNet",
         "grasp_bench.methods.common.x -> grasp_bench.methods.egf.model (methods.common -> methods.egf)"),
        ("methods/common/x.py", "from grasp_bench.bench.calibration.tolerance import perturb",
         "grasp_bench.methods.common.x -> grasp_bench.bench.calibration.tolerance (methods.common -> bench.calibration)"),
        ("reports/x.py", "from grasp_bench.methods.common import MLP",
         "grasp_bench.reports.x -> grasp_bench.methods.common (reports -> methods.common)"),
        ("reports/x.py", "from grasp_bench.bench.testing.contract import run_contract",
         "grasp_bench.reports.x -> grasp_bench.bench.testing.contract (reports -> bench.testing)"),
        ("bench/runner/sweep.py", "from grasp_bench.reports.summary import summary_table",
         "grasp_bench.bench.runner.sweep -> grasp_bench.reports.summary (bench.runner -> reports)"),
        ("bench/runner/x.py", "from grasp_bench.bench.calibration import flex",
         "grasp_bench.bench.runner.x -> grasp_bench.bench.calibration (bench.runner -> bench.calibration)"),
        ("bench/data/x.py", "from grasp_bench.bench.runner.metrics import emd",
         "grasp_bench.bench.data.x -> grasp_bench.bench.runner.metrics (bench.data -> bench.runner)"),
        ("bench/core/x.py", "from grasp_bench.bench.data import acronym",
         "grasp_bench.bench.core.x -> grasp_bench.bench.data (bench.core -> bench.data)"),
        ("bench/core/errors.py", "from grasp_bench.sim import SimConfig",
         "grasp_bench.bench.core.errors -> grasp_bench.sim (bench.core -> sim)"),
        ("bench/calibration/x.py", "from grasp_bench.methods.common import trainer",
         "grasp_bench.bench.calibration.x -> grasp_bench.methods.common (bench.calibration -> methods.common)"),
        ("bench/testing/x.py", "from grasp_bench.reports import summary",
         "grasp_bench.bench.testing.x -> grasp_bench.reports (bench.testing -> reports)"),
        ("bench/x.py", "import grasp_bench.bench.core.lie",
         "grasp_bench.bench.x -> grasp_bench.bench.core.lie (bench.? -> bench.core)"),
    ],
)
def test_an_import_against_the_direction_is_reported(tmp_path, path, source, expected):
    for name in ROOMS:
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("")
    (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / path).write_text(source + "\n")
    assert expected in violations(tmp_path)


def test_allowed_imports_are_not_reported(tmp_path):
    sources = {
        "sim/x.py": "from grasp_bench.bench.core.errors import GraspBenchError\nfrom . import y",
        "bench/core/x.py": "from grasp_bench.bench.core.errors import GraspBenchError\nimport grasp_bench",
        "bench/data/x.py": "from grasp_bench.sim import SimConfig\nfrom grasp_bench.bench.core import lie",
        "bench/runner/x.py": "from grasp_bench.bench.data.acronym import GraspFile",
        "bench/calibration/x.py": "from grasp_bench.bench.runner.objects import BenchObject",
        "bench/testing/x.py": "from grasp_bench.bench.core.registry import load_class",
        "bench/cli/x.py": "from grasp_bench.reports import report\nfrom grasp_bench.methods.common import trainer\n"
                          "from grasp_bench.bench.calibration import tolerance",
        "methods/egf/x.py": "from grasp_bench.bench.core.interface import GraspSampler\nfrom ..common import mlp",
        "methods/common/x.py": "from grasp_bench.bench.testing.contract import run_contract\n"
                               "from grasp_bench.bench.runner.metrics import nearest_positive_errors",
        "methods/template/x.py": "from grasp_bench.methods.api import TorchSampler",
        "reports/x.py": "from grasp_bench.bench.runner.store import ResultsStore",
    }
    for name in ROOMS:
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("")
    for path, source in sources.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(source + "\n")
    assert violations(tmp_path) == []


API = "grasp_bench.methods.api"


def method_import_violations(root: Path) -> list[str]:
    """'module -> imported' for every grasp-bench import of a method module that is neither
    `grasp_bench.methods.api` nor of the method's own package, and every `api` import of
    `methods/common/`."""
    out = []
    for path in sorted((root / "methods").rglob("*.py")):
        parts = path.relative_to(root / "methods").parts
        if parts[0] in ("api.py", "__init__.py"):
            continue
        module = module_name(path, root)
        own = f"grasp_bench.methods.{parts[0].removesuffix('.py')}"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        names = imported(tree, module, path.name == "__init__.py")
        for name in sorted(n for n in names if n.rsplit(".", 1)[0] not in names):  # `from M import x`: M
            if parts[0] == "common":
                bad = name == API or name.startswith(f"{API}.")
            else:
                bad = not (name == own or name.startswith((f"{own}.", f"{API}.")) or name == API)
            if bad:
                out.append(f"{module} -> {name}")
    return out


def test_methods_import_grasp_bench_only_through_the_api():
    assert method_import_violations(ROOT) == []


def test_every_built_in_method_is_held_to_the_api_rule():
    """The rule's reach: each built-in method and the template exist where the check looks and
    import the api."""
    for name in ("graspmf", "se3dif", "vsigd", "egf", "bridger", "antipodal", "template"):
        sources = "".join(p.read_text() for p in (ROOT / "methods" / name).glob("*.py"))
        assert f"from {API} import" in sources, name
    for name in ("oracle", "prior"):
        assert f"from {API} import" in (ROOT / "methods" / f"{name}.py").read_text(), name


@pytest.mark.parametrize(
    ("path", "source", "expected"),
    [
        ("methods/egf/x.py", "from grasp_bench.methods.common.mlp import MLP",
         "grasp_bench.methods.egf.x -> grasp_bench.methods.common.mlp"),
        ("methods/oracle.py", "from grasp_bench.bench.core.interface import GraspSampler",
         "grasp_bench.methods.oracle -> grasp_bench.bench.core.interface"),
        ("methods/template/x.py", "def f():\n    from grasp_bench.sim.gripper import MAX_OPENING",
         "grasp_bench.methods.template.x -> grasp_bench.sim.gripper"),
        ("methods/common/x.py", "from grasp_bench.methods.api import MLP",
         "grasp_bench.methods.common.x -> grasp_bench.methods.api"),
    ],
)
def test_an_import_around_the_api_is_reported(tmp_path, path, source, expected):
    (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / path).write_text(source + "\n")
    (tmp_path / "methods" / "egf" / "y.py").parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / "methods" / "egf" / "y.py").write_text(
        "from grasp_bench.methods.api import MLP\nfrom grasp_bench.methods.egf import model\nfrom . import z\n")
    assert method_import_violations(tmp_path) == [expected]


def test_the_api_exports_every_name_from_where_it_says():
    """Each exported name is importable, comes from its stated home, and none is listed twice."""
    import importlib

    from grasp_bench.methods import api

    for module, names in api._EXPORTS.items():
        home = importlib.import_module(module)
        for name in names:
            value = getattr(api, name)
            expected = getattr(home, name) if hasattr(home, name) else importlib.import_module(f"{module}.{name}")
            assert value is expected, f"{name} from {module}"
    assert len(api.__all__) == sum(len(names) for names in api._EXPORTS.values())
    with pytest.raises(AttributeError):
        api.not_an_export  # noqa: B018
