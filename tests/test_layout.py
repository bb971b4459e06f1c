"""The workspace's layout (docs/ARCHITECTURE.md, "Packages"): ament_python packages, one-way imports, true manifests.

Every module under src/ is read as source (its AST, nothing imported): the imports between
packages and between modules form no cycle, each package's package.xml declares what it
imports, no module is over 400 lines, the physics reaches no ROS module, and every module or
documentation section a docstring, a comment or a document names exists.
"""

from __future__ import annotations

import ast
import configparser
import io
import re
import subprocess
import sys
import tokenize
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

from tests.support import ROOT

SRC = ROOT / 'src'
PACKAGES = ['rths_common', 'rths_num', 'rths_safety', 'rths_transfer', 'rths_exp', 'rths_npc', 'rths_comp',
            'rths_stewart', 'rths_engine', 'rths_analysis', 'rths_bringup', 'rths_study']
NODES = {'rths_num': 'num_node', 'rths_transfer': 'transfer_node', 'rths_exp': 'exp_node', 'rths_npc': 'npc_node'}
ROS_MODULES = ('rclpy', 'geometry_msgs', 'rosgraph_msgs', 'builtin_interfaces', 'std_msgs', 'rcl_interfaces',
               'diagnostic_msgs', 'lifecycle_msgs', 'std_srvs', 'sensor_msgs')
"""ROS 2 packages a module may import: each is its own rosdep key."""
ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'matplotlib': 'python3-matplotlib',
    'ruamel': 'python3-ruamel.yaml', 'click': 'python3-click', 'rich': 'python3-rich', 'numba': 'python3-numba',
    'markdown': 'python3-markdown', 'rosbags': 'python3-rosbags-pip', **{name: name for name in ROS_MODULES},
}
"""The rosdep key of each third-party module (rosdistro's rosdep/python.yaml: Debian's python3-<name>, and
python3-rosbags-pip where rosdep installs from PyPI)."""
NO_ROSDEP_KEY = {'mcap': 'mcap', 'lz4': 'lz4', 'zstandard': 'zstandard', 'distributed': 'distributed',
                 'foxglove': 'foxglove-sdk'}
"""Modules rosdep has no key for (import name -> distribution): requirements.lock pins them, ./run installs them."""
ROS_SIDE = {'rths_common.ros', 'rths_common.session', 'rths_common.lockstep', 'rths_common.lockstep_io',
            'rths_common.lockstep_wire', 'rths_common.graph',
            'rths_common.handshake', 'rths_common.stops', 'rths_common.status', 'rths_common.operator'}
"""The modules through which a node talks to ROS: the physics never reaches them."""
MAX_LINES = 400


# -- the modules under src/, read as source ----------------------------------------------------------

@dataclass(frozen=True)
class Module:
    """One module of the workspace: its dotted name, its file, and whether it is a package's __init__."""

    name: str
    path: Path
    is_package: bool

    @property
    def package(self) -> str:
        """The ament package it belongs to (the first part of its name)."""
        return self.name.split('.')[0]


@cache
def modules() -> dict[str, Module]:
    """Every module under src/<package>/<package>/, subpackages included, by dotted name."""
    found = {}
    for package in PACKAGES:
        for path in sorted((SRC / package / package).rglob('*.py')):
            parts = list(path.relative_to(SRC / package).with_suffix('').parts)
            is_package = parts[-1] == '__init__'
            name = '.'.join(parts[:-1] if is_package else parts)
            found[name] = Module(name, path, is_package)
    return found


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING') or (
        isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING')


def _import_nodes(node: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement under ``node``, in functions too; not those of an ``if TYPE_CHECKING:`` block."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _type_checking(child.test):
            for other in child.orelse:
                yield from _import_nodes(ast.Module(body=[other], type_ignores=[]))
            continue
        if isinstance(child, ast.Import | ast.ImportFrom):
            yield child
        yield from _import_nodes(child)


@cache
def imported(name: str) -> tuple[frozenset[str], frozenset[str]]:
    """What module ``name`` imports: (the workspace's modules, the top-level names of everything else)."""
    module = modules()[name]
    here = name if module.is_package else name.rpartition('.')[0]
    ours: set[str] = set()
    others: set[str] = set()
    for node in _import_nodes(ast.parse(module.path.read_text(encoding='utf-8'), filename=str(module.path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif node.level:
            base = here.split('.')[:len(here.split('.')) - node.level + 1]
            targets = ['.'.join([*base, *([node.module] if node.module else [])])]
            targets = [f'{targets[0]}.{alias.name}' for alias in node.names] + targets
        else:
            targets = [f'{node.module}.{alias.name}' for alias in node.names] + [str(node.module)]
        for target in targets:
            if target.split('.')[0] not in PACKAGES:
                others.add(target.split('.')[0])
                continue
            found = target
            while found and found not in modules():  # `from pkg.mod import name`: the module, not the name
                found = found.rpartition('.')[0]
            if found and found != name:
                ours.add(found)
    return frozenset(ours), frozenset(others - set(sys.stdlib_module_names) - {'__future__'})


def module_graph() -> dict[str, set[str]]:
    """Module -> the workspace's modules it imports."""
    return {name: set(imported(name)[0]) for name in modules()}


def package_graph() -> dict[str, set[str]]:
    """Package -> the other workspace packages its modules import."""
    graph: dict[str, set[str]] = {package: set() for package in PACKAGES}
    for name, targets in module_graph().items():
        graph[name.split('.')[0]] |= {t.split('.')[0] for t in targets} - {name.split('.')[0]}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted: the cycles."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def reachable(start: str) -> set[str]:
    """Every workspace module that importing ``start`` may load, directly or through others."""
    graph = module_graph()
    seen, todo = set(), [start]
    while todo:
        for other in graph[todo.pop()] - seen:
            seen.add(other)
            todo.append(other)
    return seen


def test_the_graph_reader_sees_what_a_module_imports():
    ours, others = imported('rths_bringup.summary')
    assert {'rths_analysis.bag', 'rths_analysis.rundata', 'rths_common.params'} <= ours
    assert 'rths_engine.engine' not in ours  # only under `if TYPE_CHECKING:`
    ours, others = imported('rths_exp.equilibrium')
    assert 'scipy' in others  # imported inside a function
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert cycles({'a': {'b'}, 'b': set()}) == []


def test_no_import_cycle_between_packages():
    assert cycles(package_graph()) == []


def test_no_import_cycle_between_modules():
    assert cycles(module_graph()) == []


# -- the packages ------------------------------------------------------------------------------------

@pytest.mark.parametrize('name', PACKAGES)
def test_real_ament_python_package(name):
    folder = SRC / name
    package = parse_package(folder / 'package.xml')  # validates, maintainer e-mail included
    assert package.name == name and package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    assert all('@' in m.email and '.' in m.email.split('@')[1] for m in package.maintainers)
    cfg = configparser.ConfigParser()
    cfg.read(folder / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{name}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{name}'
    assert (folder / 'resource' / name).is_file()
    assert (folder / name / '__init__.py').is_file() or (folder / name / 'py.typed').is_file()
    if name in NODES:
        assert f"'{NODES[name]} = {name}.{NODES[name]}:main'" in (folder / 'setup.py').read_text()
    subpackages = sorted(m.name for m in modules().values() if m.is_package and m.package == name)
    setup = (folder / 'setup.py').read_text()
    for subpackage in subpackages[1:]:  # each installed: setup.py lists it
        assert f"PACKAGE + '.{subpackage.split('.', 1)[1]}'" in setup, subpackage


def declared(name: str) -> set[str]:
    """The run-time dependencies package.xml declares (exec_depend, and depend which implies it)."""
    package = parse_package(SRC / name / 'package.xml')
    return {d.name for d in (*package.exec_depends, *package.run_depends)}


@pytest.mark.parametrize('name', PACKAGES)
def test_package_xml_declares_every_package_it_imports(name):
    ours: set[str] = set()
    others: set[str] = set()
    for module in modules().values():
        if module.package == name:
            mine, theirs = imported(module.name)
            ours |= {m.split('.')[0] for m in mine} - {name}
            others |= theirs
    unknown = others - set(ROSDEP_KEYS) - set(NO_ROSDEP_KEY)
    assert not unknown, f'{name} imports {sorted(unknown)}: give each its rosdep key here'
    wanted = ours | {ROSDEP_KEYS[m] for m in others if m in ROSDEP_KEYS}
    assert wanted <= declared(name), f'{name}/package.xml lacks {sorted(wanted - declared(name))}'
    pinned = {line.split('==')[0].strip().lower() for line in (ROOT / 'requirements.lock').read_text().splitlines()}
    assert {NO_ROSDEP_KEY[m] for m in others if m in NO_ROSDEP_KEY} <= pinned


def test_bringup_declares_the_packages_whose_nodes_it_launches():
    from rths_common.step import loop_of
    from tests.support import scenario

    launched = {block.package for rig in ('none', 'stewart') for block in loop_of(scenario('npc', f'run.rig={rig}'))}
    assert launched == {'rths_num', 'rths_transfer', 'rths_exp', 'rths_npc', 'rths_stewart'}
    assert launched <= declared('rths_bringup')


def drawn_dependencies() -> tuple[set[tuple[str, str]], set[tuple[str, str]]]:
    """The edges of docs/ARCHITECTURE.md's diagram of the packages: (imports, launches)."""
    text = (ROOT / 'docs' / 'ARCHITECTURE.md').read_text(encoding='utf-8')
    section = text[text.index('## Packages'):text.index('\n## ', text.index('## Packages') + 1)]
    diagram = section[section.index('```mermaid'):section.index('```', section.index('```mermaid') + 3)]
    imports: set[tuple[str, str]] = set()
    launches: set[tuple[str, str]] = set()
    for line in diagram.splitlines():
        edge = re.fullmatch(r'\s*(\w+) (-->|-\. launches \.->) (\w+(?: & \w+)*)', line)
        if edge:
            (imports if edge.group(2) == '-->' else launches).update(
                (edge.group(1), target) for target in edge.group(3).split(' & '))
    return imports, launches


def test_the_architecture_draws_the_dependencies_as_they_are():
    from rths_common.step import loop_of
    from tests.support import scenario

    imports, launches = drawn_dependencies()
    graph = package_graph()
    assert imports == {(name, other) for name in PACKAGES for other in graph[name] if other != 'rths_common'}
    assert all('rths_common' in graph[name] for name in PACKAGES if name != 'rths_common')  # "not drawn"
    packages = {block.package for rig in ('none', 'stewart') for block in loop_of(scenario('npc', f'run.rig={rig}'))}
    assert launches == {('rths_bringup', package) for package in packages}


def test_the_declared_dependencies_between_packages_form_no_cycle():
    graph = {name: declared(name) & set(PACKAGES) for name in PACKAGES}
    assert cycles(graph) == []
    assert all(package_graph()[name] <= graph[name] for name in PACKAGES)


@pytest.mark.parametrize('name', PACKAGES)
def test_every_package_names_its_public_api(name):
    import importlib

    package = importlib.import_module(name)
    assert package.__all__, name
    for exported in package.__all__:
        assert getattr(package, exported) is not None, f'{name}.{exported}'
    assert (SRC / name / name / 'errors.py').is_file(), f'{name} has no errors module'


def test_the_bringup_package_loads_its_modules_only_when_asked():
    done = subprocess.run([sys.executable, '-c', 'import sys, rths_bringup; print("matplotlib" in sys.modules, '
                           '"rclpy" in sys.modules)'], capture_output=True, text=True, timeout=60, check=True)
    assert done.stdout.split() == ['False', 'False']


def test_no_module_is_over_400_lines():
    long = {m.path.relative_to(SRC).as_posix(): lines for m in modules().values()
            if (lines := m.path.read_bytes().count(b'\n')) > MAX_LINES}
    assert not long, f'over {MAX_LINES} lines (wc -l): {long}'


# -- the physics imports no ROS ----------------------------------------------------------------------

def physics_modules() -> list[Module]:
    """Every module of the physics and the engines, subpackages included, but the nodes' ROS adapters."""
    return [m for m in modules().values()
            if m.package in ('rths_common', 'rths_num', 'rths_safety', 'rths_transfer', 'rths_exp', 'rths_npc',
                             'rths_comp', 'rths_stewart', 'rths_engine')
            and not m.name.endswith(('_node', '_driver')) and m.name not in ROS_SIDE]


def test_physics_imports_no_ros():
    physics = physics_modules()
    assert {m.name.rpartition('.')[2] for m in physics} >= {
        'excitation', 'disc', 'interface', 'actuator', 'couplings', 'contact', 'beam', 'equilibrium', 'npc',
        'lowpass', 'params', 'planar', 'cdr', 'step', 'block', 'kinematics', 'frames', 'rig', 'supervisor'}
    assert {'rths_stewart.backends', 'rths_stewart.backends.base', 'rths_stewart.backends.sim',
            'rths_stewart.backends.udp'} <= {m.name for m in physics}
    for module in physics:
        assert not imported(module.name)[1] & set(ROS_MODULES), module.name
        assert not reachable(module.name) & ROS_SIDE, module.name  # nor through a module that does


def test_engine_imports_no_ros():
    for name in ('rths_engine.engine', 'rths_engine.fast', 'rths_bringup.runs', 'rths_analysis.bag',
                 'rths_analysis.findings', 'rths_analysis.rundata'):
        for module in (name, *reachable(name)):
            assert not imported(module)[1] & set(ROS_MODULES), f'{name} through {module}'


# -- references in docstrings, comments and documents resolve ----------------------------------------

DOCS = ROOT / 'docs'
MODULE_REF = re.compile(r'(?<![\w/.-])rths_[a-z]+(?:\.[A-Za-z_]\w*)*')
PATH_REF = re.compile(r'(?<![\w./-])(?:src/)?(rths_[a-z]+)/([\w/]+\.(?:py|xml))\b')
FILE_REF = re.compile(r'(?<![\w./-])((?:src|tests|bench|config|docs)/[\w/.-]*\w\.(?:py|xml|yaml|md))\b')
DOC_NAME = r'(?:(?:docs/)?(?:ARCHITECTURE|MODEL|ANALYSIS|STEWART|SAFETY|PERFORMANCE|GUIDE)\.md|README(?:\.md)?)'
DOC_REF = re.compile(rf'(?<![\w/]){DOC_NAME}')
SECTIONS_REF = re.compile(rf'(?<![\w/])(?:{DOC_NAME})((?:(?:,\s*|\s*/\s*|\s*[–-]\s*|\s+and\s+|\s+)§\d+)+)')
TITLE_REF = re.compile(rf'(?<![\w/])(?:{DOC_NAME}),\s+(?!{DOC_NAME})(?:"([^"]+)"|([A-Z][^)(;"]*)(?=[);]))')
RUN_REF = re.compile(r'\bros2 run (rths_\w+) (\w+)|\binstall/(rths_\w+)/lib/(rths_\w+)/(\w+)')
NOT_MODULES = {'rths_tls', 'rths_udp', 'rths_hosts', 'rths_test'}
"""Names that are not modules: Fast DDS transport and profile names of the generated profiles."""


def texts() -> Iterator[tuple[str, str]]:
    """(where, text) of every docstring and comment of src/, tests/ and bench/, and of every document."""
    for folder in (SRC, ROOT / 'tests', ROOT / 'bench'):
        for path in sorted(set(folder.rglob('*.py')) - {Path(__file__).resolve()}):  # its examples are not
            source = path.read_text(encoding='utf-8')
            where = path.relative_to(ROOT).as_posix()
            for node in ast.walk(ast.parse(source)):
                if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) \
                        and isinstance(node.value.value, str):
                    yield f'{where}:{node.lineno}', node.value.value
            for token in tokenize.generate_tokens(io.StringIO(source).readline):
                if token.type == tokenize.COMMENT:
                    yield f'{where}:{token.start[0]}', token.string
    for path in (ROOT / 'README.md', *sorted(DOCS.glob('*.md'))):
        for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), start=1):
            yield f'{path.relative_to(ROOT).as_posix()}:{number}', line


@cache
def top_level_names(name: str) -> dict[str, set[str] | None]:
    """The names a module defines at its top level; for a class, the names its body defines (None otherwise)."""
    tree = ast.parse(modules()[name].path.read_text(encoding='utf-8'))
    names: dict[str, set[str] | None] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef | ast.ClassDef)} | {
                t.id for n in node.body if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)} | {
                n.target.id for n in node.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            names[node.name] = None
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                for leaf in ast.walk(target):
                    if isinstance(leaf, ast.Name):
                        names[leaf.id] = None
            if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id in ('__all__', '_EXPORTS')
                                                    for t in node.targets):
                for constant in ast.walk(node.value):  # a lazy package's names
                    if isinstance(constant, ast.Constant) and isinstance(constant.value, str):
                        names.setdefault(constant.value, None)
        elif isinstance(node, ast.Import | ast.ImportFrom):
            for alias in node.names:
                names[(alias.asname or alias.name).split('.')[0]] = None
    return names


def module_reference_problem(reference: str) -> str | None:
    """Why ``reference`` (``rths_x.y`` or ``rths_x.y.Name.attr``) names nothing, or None if it resolves."""
    parts = reference.split('.')
    if parts[0] in NOT_MODULES:
        return None
    if parts[0] not in PACKAGES:
        return f'{parts[0]}: no such package'
    depth = max(i for i in range(1, len(parts) + 1) if '.'.join(parts[:i]) in modules())
    rest = parts[depth:]
    if not rest:
        return None
    names = top_level_names('.'.join(parts[:depth]))
    if rest[0] not in names:
        return f'{".".join(parts[:depth])} has no {rest[0]}'
    members = names[rest[0]]
    if len(rest) > 1 and members is not None and rest[1] not in members:
        return f'{".".join(parts[:depth + 1])} has no {rest[1]}'
    return None


def path_reference_problem(package: str, rest: str) -> str | None:
    """Why ``package``/``rest`` (``rths_x/y.py``, also ``src/rths_x/rths_x/y.py``) is no file, or None."""
    if package not in PACKAGES:
        return f'{package}: no such package'
    if (SRC / package / rest).is_file() or (SRC / package / package / rest).is_file():
        return None
    return f'{package}/{rest}: no such file'


@cache
def executables() -> dict[str, set[str]]:
    """Each package's executables: the console scripts its setup.py installs to lib/<package>."""
    return {name: set(re.findall(r"'(\w+) = [\w.]+:\w+'", (SRC / name / 'setup.py').read_text()))
            for name in PACKAGES}


def doc_file(name: str) -> Path:
    """The document a reference names (README or docs/X.md)."""
    return ROOT / 'README.md' if name.startswith('README') else DOCS / f'{name.removeprefix("docs/")}'


@cache
def headings(path: Path) -> list[str]:
    """A document's section titles: its headings, and the bold run-in titles of its paragraphs."""
    text = path.read_text(encoding='utf-8')
    titles = [line.lstrip('#').strip() for line in text.splitlines() if re.match(r'#{1,4} ', line)]
    titles += re.findall(r'^\*\*([^*]+?)\.?\*\*', text, flags=re.M)
    return [title.replace('`', '') for title in titles]


def numbered_sections(path: Path) -> set[int]:
    """The numbers of a document's numbered sections ('## 9. Time stepping')."""
    return {int(m) for m in re.findall(r'^#+ (\d+)\.', path.read_text(encoding='utf-8'), flags=re.M)}


def reference_problems(where: str, text: str) -> Iterator[str]:
    """Every reference in ``text`` that names no module, file, document or section."""
    for match in MODULE_REF.finditer(text):
        problem = module_reference_problem(match.group(0))
        if problem:
            yield f'{where}: {match.group(0)}: {problem}'
    for match in PATH_REF.finditer(text):
        problem = path_reference_problem(match.group(1), match.group(2))
        if problem:
            yield f'{where}: {match.group(0)}: {problem}'
    for match in FILE_REF.finditer(text):
        if not (ROOT / match.group(1)).exists():
            yield f'{where}: {match.group(1)}: no such file'
    for match in RUN_REF.finditer(text):
        package, executable = match.group(1) or match.group(3), match.group(2) or match.group(5)
        if package not in executables() or executable not in executables()[package]:
            yield f'{where}: {match.group(0)}: {package} has no executable {executable}'
    for match in DOC_REF.finditer(text):
        path = doc_file(match.group(0))
        if not path.is_file():
            yield f'{where}: {match.group(0)}: no such document'
    for match in SECTIONS_REF.finditer(text):
        path = doc_file(match.group(0).split()[0].rstrip(','))
        for number in re.findall(r'§(\d+)', match.group(1)):
            if path.is_file() and int(number) not in numbered_sections(path):
                yield f'{where}: {match.group(0)}: {path.name} has no §{number}'
    for match in TITLE_REF.finditer(text):
        path = doc_file(match.group(0).split(',')[0])
        title = ' '.join((match.group(1) or match.group(2)).split()).replace('`', '')  # a wrapped title is one line
        if path.is_file() and not any(h.lower().startswith(title.lower()) for h in headings(path)):
            yield f'{where}: {match.group(0)}: {path.name} has no section "{title}"'


def test_the_reference_checker_finds_what_is_stale():
    assert module_reference_problem('rths_common.lockstep.LockstepNode.run') is None
    assert module_reference_problem('rths_bringup.hosts.udp_peers_profile') is None
    assert module_reference_problem('rths_engine.Simulation') is None  # a lazy package's export
    assert module_reference_problem('rths_common.node') == 'rths_common has no node'
    assert module_reference_problem('rths_common.lockstep.Node') == 'rths_common.lockstep has no Node'
    assert module_reference_problem('rths_core.x') == 'rths_core: no such package'
    assert path_reference_problem('rths_common', 'fastdds_profile.xml') is None
    assert path_reference_problem('rths_common', 'qos.py') == 'rths_common/qos.py: no such file'
    assert list(reference_problems('x', 'src/rths_common/rths_common/fastdds_profile.xml, tests/test_layout.py')) == []
    assert list(reference_problems('x', '(tests/rths_transfer/test_stewart_run.py)')) == [
        'x: tests/rths_transfer/test_stewart_run.py: no such file']
    assert list(reference_problems('x', 'docs/MODEL.md §9/§12, (docs/SAFETY.md, "Ramps")')) == []
    assert list(reference_problems('x', 'MODEL.md §99')) == ['x: MODEL.md §99: MODEL.md has no §99']
    assert list(reference_problems('x', '(docs/ARCHITECTURE.md, "What is reproducible\n    across machines")')) == []
    assert list(reference_problems('x', '(docs/ARCHITECTURE.md, "Real time")')) == [
        'x: docs/ARCHITECTURE.md, "Real time": ARCHITECTURE.md has no section "Real time"']
    assert list(reference_problems('x', 'docs/NOTES.md')) == ['x: docs/NOTES.md: no such file']
    runs = 'ros2 run rths_stewart stewart_driver; install/rths_num/lib/rths_num/num_node'
    assert list(reference_problems('x', runs)) == []
    assert list(reference_problems('x', 'ros2 run rths_transfer stewart_driver')) == [
        'x: ros2 run rths_transfer stewart_driver: rths_transfer has no executable stewart_driver']


def test_every_reference_to_a_module_or_a_section_resolves():
    problems = [problem for where, text in texts() for problem in reference_problems(where, text)]
    assert not problems, '\n'.join(problems)
