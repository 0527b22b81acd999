"""Imports run one way between the package's rooms (read from the source with `ast`):

* the package root's own modules (`errors`, `hashing`, `atomic`) import no room;
* `sim/` imports nothing from `bench/`, `methods/` or `reports/`: the simulator stands alone;
* `bench/` (all but its CLI) imports no method, no report and not the CLI;
* a method imports no other method (`methods/common/` and `methods/api.py` are shared), nor the
  CLI or `reports/`;
* `reports/` imports no method and not the CLI;
* the CLI (`bench/cli/`, `bench/__main__.py`) wires everything, but reaches a particular
  method's commands through `grasp_bench.commands` entry points, not by importing it.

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
SHARED_METHOD_MODULES = ("common", "api")  # what every method may import: the shared layer


def room(module: str) -> str:
    """The room of a dotted module name under `grasp_bench`: base, sim, bench, cli, reports,
    methods (the package itself), methods.common or methods.NAME."""
    parts = module.split(".")[1:]
    if not parts or parts[0] not in ROOMS:
        return "base"
    if parts[0] == "bench" and len(parts) > 1 and parts[1] in ("cli", "__main__"):
        return "cli"
    if parts[0] == "bench" and len(parts) > 1 and parts[1] == "core":
        return "bench.core"
    if parts[0] == "methods" and len(parts) > 1:
        return "methods.common" if parts[1] in SHARED_METHOD_MODULES else f"methods.{parts[1]}"
    return parts[0]


def allowed(src: str, dst: str) -> bool:
    """Whether a module of room `src` may import one of room `dst`."""
    if src == dst or dst == "base":
        return True
    lower = {"base": set(), "bench.core": set(), "sim": {"bench.core"}, "bench": {"bench.core", "sim"},
             "reports": {"bench.core", "sim", "bench"}}
    if src in lower:
        return dst in lower[src]
    if src == "cli":
        return dst in ("bench.core", "sim", "bench", "reports", "methods", "methods.common")
    if src.startswith("methods."):
        return dst in ("bench.core", "sim", "bench", "methods") or (dst == "methods.common" and src != dst)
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
    assert len(list((ROOT / "sim").glob("*.py"))) > 5


@pytest.mark.parametrize(
    ("path", "source", "expected"),
    [
        ("sim/x.py", "from grasp_bench.bench.data.acronym import GraspFile",
         "grasp_bench.sim.x -> grasp_bench.bench.data.acronym (sim -> bench)"),
        ("sim/x.py", "def f():\n    from ..bench import store",
         "grasp_bench.sim.x -> grasp_bench.bench.store (sim -> bench)"),
        ("bench/cli/toy_cmd.py", "import grasp_bench.methods.graspmf.toy_seam",
         "grasp_bench.bench.cli.toy_cmd -> grasp_bench.methods.graspmf.toy_seam (cli -> methods.graspmf)"),
        ("methods/egf/sampler.py", "from grasp_bench.methods.graspmf import flow",
         "grasp_bench.methods.egf.sampler -> grasp_bench.methods.graspmf (methods.egf -> methods.graspmf)"),
        ("methods/common/x.py", "from grasp_bench.methods.egf.model import EGFNet",
         "grasp_bench.methods.common.x -> grasp_bench.methods.egf.model (methods.common -> methods.egf)"),
        ("reports/x.py", "from grasp_bench.methods.common import MLP",
         "grasp_bench.reports.x -> grasp_bench.methods.common (reports -> methods.common)"),
        ("bench/sweep.py", "from grasp_bench.reports.summary import summary_table",
         "grasp_bench.bench.sweep -> grasp_bench.reports.summary (bench -> reports)"),
        ("bench/core/errors.py", "from grasp_bench.sim import SimConfig",
         "grasp_bench.bench.core.errors -> grasp_bench.sim (bench.core -> sim)"),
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
        "bench/x.py": "from grasp_bench.sim import SimConfig",
        "bench/cli/x.py": "from grasp_bench.reports import report\nfrom grasp_bench.methods.common import trainer",
        "methods/egf/x.py": "from grasp_bench.bench.core.interface import GraspSampler\nfrom ..common import mlp",
        "methods/template/x.py": "from grasp_bench.methods.api import TorchSampler",
        "reports/x.py": "from grasp_bench.bench.store import ResultsStore",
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
