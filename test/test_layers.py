"""The folder tree is the architecture: each library package's sub-folders are its layers, and these
tests hold the import rules that make the picture true (README "Layout").

- rospy and everything built on it (message classes, tf2, diagnostic_updater, dynamic_reconfigure)
  only under ``ros/``;
- CasADi only under ``mecanum_nav/controller/``;
- matplotlib only under ``mecanum_nav/offline/``;
- the plain-data top level of a package never reaches up into its own ``ros/``, ``offline/`` or
  ``controller/`` layers (``controller/settings.py`` is plain data and may be used anywhere);
- ``ros/`` and the node executables in ``nodes/`` never import ``offline/`` (mission_monitor runs
  the offline report tool as a process of its own);
- no package has an import cycle (in ``controller/``: mpc -> solvers -> qp, nlp -> backend).

Imports are read with ``ast``, function-local ones included, so a lazy import cannot hide a
violation; a second check imports the scenario loader and the estimation pipeline in a fresh
interpreter and looks at what got loaded.
"""
import ast
import os
import subprocess
import sys

import networkx as nx
import pytest

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ('mecanum_nav', 'marvelmind_bridge', 'mecanum_base', 'mecanum_common')

# The ROS run time (rospkg, a file-system lookup of package paths, is not part of it).
ROS_MODULES = ('rospy', 'rosgraph', 'roslib', 'tf2_ros', 'tf', 'diagnostic_updater',
               'dynamic_reconfigure', 'genpy', 'actionlib')
MESSAGE_SUFFIXES = ('.msg', '.srv', '.cfg')
# Which folder of which package may import what (folder relative to src/<pkg>/<pkg>/).
ALLOWED = {
    'ros': lambda pkg, folder: folder.startswith('ros'),
    'casadi': lambda pkg, folder: pkg == 'mecanum_nav' and folder.startswith('controller'),
    'matplotlib': lambda pkg, folder: pkg == 'mecanum_nav' and folder.startswith('offline'),
}
UPPER_LAYERS = ('ros', 'offline', 'controller')
NOT_FROM_ROS = ('offline',)  # layers that ros/ and nodes/ may not import
# The navigator and the planner are ROS-free cores the node and the offline tools both call:
# neither reaches into them.
NOT_FROM_CORES = {'navigation': ('ros', 'offline'), 'planning': ('ros', 'offline', 'controller')}


def _library_files(pkg):
    root = os.path.join(WS, 'src', pkg, 'src', pkg)
    for dirpath, _, names in os.walk(root):
        for name in names:
            if name.endswith('.py'):
                path = os.path.join(dirpath, name)
                yield path, os.path.relpath(dirpath, root).replace(os.sep, '/').lstrip('.')


def _imported_modules(path):
    with open(path) as stream:
        tree = ast.parse(stream.read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                raise AssertionError('%s:%d: relative import; the layers use absolute imports'
                                     % (path, node.lineno))
            yield node.lineno, node.module


def _kind(module):
    top = module.split('.')[0]
    if top in ROS_MODULES or module.endswith(MESSAGE_SUFFIXES) or '.msg.' in module:
        return 'ros'
    if top in ('casadi', 'matplotlib'):
        return top
    return None


def _violations(pkg):
    found = []
    for path, folder in _library_files(pkg):
        rel = os.path.relpath(path, WS)
        for line, module in _imported_modules(path):
            kind = _kind(module)
            if kind and not ALLOWED[kind](pkg, folder):
                found.append('%s:%d imports %s (%s only in its layer)' % (rel, line, module, kind))
            parts = module.split('.')
            if folder.startswith('ros') and _reaches_into(parts, NOT_FROM_ROS):
                found.append('%s:%d: the ros layer imports the %s layer (%s)'
                             % (rel, line, parts[1], module))
            for core, layers in NOT_FROM_CORES.items():
                if folder.startswith(core) and _reaches_into(parts, layers):
                    found.append('%s:%d: the %s core imports the %s layer (%s)'
                                 % (rel, line, core, parts[1], module))
            if (folder == '' and parts[0] == pkg and len(parts) > 1 and parts[1] in UPPER_LAYERS
                    and module != pkg + '.controller.settings'):
                found.append('%s:%d: plain-data top level imports the %s layer (%s)'
                             % (rel, line, parts[1], module))
    return found


def _reaches_into(parts, layers):
    return len(parts) > 1 and parts[0] in PACKAGES and parts[1] in layers


def _node_executables(pkg):
    folder = os.path.join(WS, 'src', pkg, 'nodes')
    if not os.path.isdir(folder):
        return []
    return sorted(os.path.join(folder, name) for name in os.listdir(folder)
                  if os.path.isfile(os.path.join(folder, name)))


def _import_graph(src_dir, pkg):
    """Directed graph: module -> every module of the package it imports, function-local imports
    included (``from a import b`` counts for a and, if it is a module, a.b). A module importing
    itself (offline/campaign.py does, for its spawned workers) is not a cycle."""
    paths = {}
    for dirpath, _, names in os.walk(os.path.join(src_dir, pkg)):
        for name in names:
            if name.endswith('.py'):
                path = os.path.join(dirpath, name)
                module = os.path.relpath(path, src_dir)[:-len('.py')].replace(os.sep, '.')
                paths[module[:-len('.__init__')] if module.endswith('.__init__') else module] = path
    graph = nx.DiGraph()
    graph.add_nodes_from(paths)
    for module, path in paths.items():
        with open(path) as stream:
            tree = ast.parse(stream.read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                targets = [node.module] + ['%s.%s' % (node.module, a.name) for a in node.names]
            else:
                continue
            graph.add_edges_from((module, target) for target in targets
                                 if target in paths and target != module)
    return graph


@pytest.mark.parametrize('pkg', PACKAGES)
def test_layers_import_only_what_they_may(pkg):
    assert _violations(pkg) == []


@pytest.mark.parametrize('pkg', PACKAGES)
def test_node_executables_do_not_import_the_offline_layer(pkg):
    found = ['%s:%d imports %s' % (os.path.relpath(path, WS), line, module)
             for path in _node_executables(pkg) for line, module in _imported_modules(path)
             if _reaches_into(module.split('.'), NOT_FROM_ROS)]
    assert found == []


@pytest.mark.parametrize('pkg', PACKAGES)
def test_no_import_cycle_inside_a_package(pkg):
    graph = _import_graph(os.path.join(WS, 'src', pkg, 'src'), pkg)
    assert sorted(nx.simple_cycles(graph)) == []


def test_the_controller_back_ends_depend_one_way():
    """backend.py is shared by both back-ends and imports neither; solvers.py chooses one."""
    graph = _import_graph(os.path.join(WS, 'src', 'mecanum_nav', 'src'), 'mecanum_nav')
    controller = 'mecanum_nav.controller.'
    for back_end in ('qp', 'nlp'):
        assert graph.has_edge(controller + back_end, controller + 'backend')
        assert graph.has_edge(controller + 'solvers', controller + back_end)
    assert not any(target.startswith(controller) for target in graph.successors(
        controller + 'backend'))


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_layer_folder_is_a_listed_python_package(pkg):
    root = os.path.join(WS, 'src', pkg, 'src', pkg)
    folders = sorted(d for d in os.listdir(root)
                     if os.path.isdir(os.path.join(root, d)) and d != '__pycache__')
    assert 'ros' in folders
    with open(os.path.join(WS, 'src', pkg, 'setup.py')) as stream:
        setup_text = stream.read()
    for folder in folders:
        assert os.path.isfile(os.path.join(root, folder, '__init__.py')), folder
        assert "'%s.%s'" % (pkg, folder) in setup_text, '%s.%s missing in setup.py' % (pkg, folder)


def _loaded_after_import(modules):
    code = ('import sys\n' + ''.join('import %s\n' % m for m in modules)
            + 'print(" ".join(sorted(m.split(".")[0] for m in sys.modules)))')
    out = subprocess.run([sys.executable, '-c', code], stdout=subprocess.PIPE, check=True,
                         universal_newlines=True).stdout.split()
    return set(out)


def test_scenario_loader_and_core_load_neither_casadi_nor_rospy():
    loaded = _loaded_after_import(['mecanum_nav.scenario', 'mecanum_nav.mission',
                                   'mecanum_nav.markers', 'mecanum_nav.obstacle_tracker',
                                   'mecanum_nav.reference', 'mecanum_nav.runlog',
                                   'mecanum_nav.controller.settings'])
    assert 'casadi' not in loaded and 'rospy' not in loaded and 'matplotlib' not in loaded


def test_estimation_and_drivers_load_no_rospy():
    loaded = _loaded_after_import(['marvelmind_bridge.estimation.ingest',
                                   'marvelmind_bridge.driver.protocol',
                                   'marvelmind_bridge.sim.hedge_sim',
                                   'mecanum_base.kinematics', 'mecanum_base.driver.motor_protocol',
                                   'mecanum_base.sim.wheel_sim'])
    assert 'rospy' not in loaded


def test_the_cycle_check_sees_a_lazy_cycle(tmp_path):
    """Two modules importing each other, one of them inside a function, form a cycle."""
    package = tmp_path / 'pkg'
    package.mkdir()
    (package / '__init__.py').write_text('')
    (package / 'a.py').write_text('from pkg import b\n')
    (package / 'b.py').write_text('def f():\n    from pkg.a import g\n')
    (package / 'c.py').write_text('from pkg import c\n')   # itself: no cycle
    assert sorted(nx.simple_cycles(_import_graph(str(tmp_path), 'pkg'))) in (
        [['pkg.a', 'pkg.b']], [['pkg.b', 'pkg.a']])


def test_the_checker_sees_a_violation(tmp_path):
    """The rules can fail: a top-level module importing rospy lazily is reported."""
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    import rospy\n')
    assert [m for _, m in _imported_modules(str(bad))] == ['rospy']
    assert _kind('rospy') == 'ros' and _kind('mecanum_nav.msg') == 'ros'
    assert not ALLOWED['ros']('mecanum_nav', '') and ALLOWED['ros']('mecanum_nav', 'ros')
    assert _reaches_into('mecanum_nav.offline.report'.split('.'), NOT_FROM_ROS)
    assert not _reaches_into('mecanum_nav.runlog'.split('.'), NOT_FROM_ROS)
