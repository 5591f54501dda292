"""launch/*.launch.py, checked without ``launch`` (not installable here): parsed with ``ast``.

Checked: the files compile and define ``generate_launch_description``; they use only
launch / launch_ros names (and keyword arguments) that exist in Jazzy; every executable is a
console script in setup.py, every node name is the node's own (the params files are keyed by
it), every package-share path exists in the source tree and is installed by setup.py's
data_files; every LaunchConfiguration is declared (with a default and a description) and every
argument is used; every remapped name is a topic of that node and every parameter set directly
is declared by it (found by instantiating the nodes in-process); calls into loom_avoid_ros
match the real signatures, and the parameters sim.launch.py takes from
``launcher.node_parameters`` are declared by the nodes for every shipped scenario.
"""

import ast
from glob import glob
import importlib
import inspect
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'loom_avoid_ros'
LAUNCH_FILES = sorted((ROOT / 'launch').glob('*.launch.py'))
RECORDER_MISSING = not (ROOT / PACKAGE / 'nodes' / 'recorder.py').is_file()

# Names of the Jazzy launch / launch_ros API these files may use, with the keyword arguments
# each accepts (None: not checked). From launch 3.4 / launch_ros 0.26 (Jazzy).
_EXECUTE = {'output', 'emulate_tty', 'respawn', 'respawn_delay', 'condition', 'additional_env',
            'env', 'cwd', 'sigterm_timeout', 'sigkill_timeout', 'prefix', 'log_cmd', 'on_exit',
            'shell', 'name'}
LAUNCH_API = {
    'launch': {'LaunchDescription': {'deprecated_reason'}, 'LaunchContext': None},
    'launch.actions': {
        'DeclareLaunchArgument': {'default_value', 'description', 'choices'},
        'OpaqueFunction': {'function', 'args', 'kwargs'},
        'RegisterEventHandler': {'event_handler'},
        'Shutdown': {'reason'},
        'EmitEvent': {'event'},
        'GroupAction': {'actions', 'scoped', 'forwarding', 'launch_configurations',
                        'condition'},
        'IncludeLaunchDescription': {'launch_arguments', 'condition'},
        'LogInfo': {'msg'},
        'SetEnvironmentVariable': {'name', 'value'},
        'TimerAction': {'period', 'actions', 'cancel_on_shutdown'},
    },
    'launch.conditions': {'IfCondition': set(), 'UnlessCondition': set()},
    'launch.event_handlers': {'OnProcessExit': {'target_action', 'on_exit'},
                              'OnProcessStart': {'target_action', 'on_start'}},
    'launch.substitutions': {'LaunchConfiguration': {'default'}, 'PathJoinSubstitution': set(),
                             'PythonExpression': set(), 'TextSubstitution': {'text'},
                             'EnvironmentVariable': {'default_value'}},
    'launch_ros.actions': {
        'Node': {'executable', 'package', 'name', 'namespace', 'exec_name', 'parameters',
                 'remappings', 'ros_arguments', 'arguments'} | _EXECUTE,
        'PushRosNamespace': {'namespace'},
        'SetParameter': {'name', 'value'},
        'SetRemap': {'src', 'dst'},
    },
    'launch_ros.substitutions': {'FindPackageShare': set(), 'ExecutableInPackage': set()},
}
STDLIB_OK = {'os', 'pathlib'}


# parsing -------------------------------------------------------------------------------------

def _module_constants(tree):
    out = {}
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name)
                and isinstance(node.value, ast.Constant)):
            out[node.targets[0].id] = node.value.value
    return out


def _text(node, consts):
    """A constant, a module constant or an f-string of those; else None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.Name) and isinstance(consts.get(node.id), str):
        return consts[node.id]
    if isinstance(node, ast.JoinedStr):
        parts = []
        for value in node.values:
            if isinstance(value, ast.FormattedValue):
                value = value.value
            part = _text(value, consts)
            if part is None:
                return None
            parts.append(part)
        return ''.join(parts)
    return None


def _setup():
    """(console scripts {exe: module}, installed files {share-relative dest: source path})."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    consts = _module_constants(tree)
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', '') == 'setup')
    kwargs = {k.arg: k.value for k in call.keywords}
    scripts = {}
    entry = kwargs['entry_points']
    for key, value in zip(entry.keys, entry.values):
        if _text(key, consts) == 'console_scripts':
            for item in value.elts:
                name, target = (s.strip() for s in _text(item, consts).split('='))
                scripts[name] = target.split(':')[0]
    installed = {}
    for item in kwargs['data_files'].elts:
        dest_node, files_node = item.elts
        dest = _text(dest_node, consts)
        if isinstance(files_node, ast.Call) and getattr(files_node.func, 'id', '') == 'glob':
            with_root = str(ROOT / _text(files_node.args[0], consts))
            files = [str(Path(p).relative_to(ROOT)) for p in sorted(glob(with_root))]
        else:
            files = [_text(e, consts) for e in files_node.elts]
        for source in files:
            installed[f'{dest}/{Path(source).name}'] = ROOT / source
    return scripts, installed


SCRIPTS, INSTALLED = _setup()


class LaunchFile:
    """What one launch file names, read from its syntax tree."""

    def __init__(self, path):
        self.path = path
        self.source = path.read_text()
        self.tree = ast.parse(self.source, str(path))
        self.consts = _module_constants(self.tree)
        self.imports = {}  # local name -> (module, name)
        for node in ast.walk(self.tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                for alias in node.names:
                    self.imports[alias.asname or alias.name] = (node.module, alias.name)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    self.imports[alias.asname or alias.name] = (alias.name, None)
        self.variables = {}  # name -> assigned expression (any scope; names are unique here)
        for node in ast.walk(self.tree):
            if (isinstance(node, ast.Assign) and len(node.targets) == 1
                    and isinstance(node.targets[0], ast.Name)):
                self.variables[node.targets[0].id] = node.value

    def resolve(self, node):
        while isinstance(node, ast.Name) and node.id in self.variables:
            node = self.variables[node.id]
        return node

    def callee(self, call):
        func = call.func
        name = func.id if isinstance(func, ast.Name) else getattr(func, 'attr', None)
        return self.imports.get(name, (None, name))

    def calls(self, name=None):
        out = []
        for node in ast.walk(self.tree):
            if isinstance(node, ast.Call) and (name is None or self.callee(node)[1] == name):
                out.append(node)
        return out

    def text(self, node):
        return _text(self.resolve(node), self.consts)

    def launch_configuration(self, node):
        """The argument name if ``node`` is LaunchConfiguration('name'), else None."""
        node = self.resolve(node)
        if isinstance(node, ast.Call) and self.callee(node)[1] == 'LaunchConfiguration':
            return self.text(node.args[0])
        return None

    def share_path(self, node):
        """'config/x.yaml' if ``node`` is PathJoinSubstitution([FindPackageShare(pkg), ...])."""
        node = self.resolve(node)
        if not (isinstance(node, ast.Call) and self.callee(node)[1] == 'PathJoinSubstitution'):
            return None
        first, *rest = node.args[0].elts
        first = self.resolve(first)
        assert isinstance(first, ast.Call) and self.callee(first)[1] == 'FindPackageShare', (
            f'{self.path.name}: PathJoinSubstitution not rooted at FindPackageShare')
        assert self.text(first.args[0]) == PACKAGE
        parts = [self.text(p) for p in rest]
        assert None not in parts, f'{self.path.name}: non-constant share path {parts}'
        return '/'.join(parts)

    @staticmethod
    def kwargs(call):
        return {k.arg: k.value for k in call.keywords if k.arg}

    def nodes(self):
        """{executable: Node call} (each executable once per file)."""
        out = {}
        for call in self.calls('Node'):
            exe = self.text(self.kwargs(call)['executable'])
            assert exe not in out, f'{self.path.name}: {exe} launched twice'
            out[exe] = call
        return out

    def arguments(self):
        """{name: DeclareLaunchArgument call}."""
        out = {}
        for call in self.calls('DeclareLaunchArgument'):
            name = self.text(call.args[0])
            assert name not in out, f'{self.path.name}: argument {name} declared twice'
            out[name] = call
        return out

    def remappings(self, node_call):
        value = self.kwargs(node_call).get('remappings')
        if value is None:
            return []
        return [(self.text(pair.elts[0]), pair.elts[1]) for pair in self.resolve(value).elts]


PARSED = {p.name: LaunchFile(p) for p in LAUNCH_FILES}
ids = [p.name for p in LAUNCH_FILES]


def _node_interface(ros, exe):
    """(node name, declared parameter names, relative topic names), instantiated in-process."""
    context, _ = ros
    classes = {'perception_emulator': ('perception_emulator', 'PerceptionEmulator'),
               'avoidance': ('avoidance', 'AvoidanceNode'), 'sim': ('sim', 'SimNode'),
               'camera_perception': ('camera_perception', 'CameraPerceptionNode')}
    if exe not in classes:
        pytest.skip(f'no in-process interface check for {exe}')
    module, class_name = classes[exe]
    cls = getattr(importlib.import_module(f'{PACKAGE}.nodes.{module}'), class_name)
    node = cls(context=context)
    try:
        from loom_avoid_ros.nodes.common import declare_executor
        declare_executor(node)  # run_node declares it on every executable's node
        params = set(node.list_parameters([], 0).names)
        topics = {e.topic_name.lstrip('/') for e in (*node.subscriptions, *node.publishers)}
        return node.get_name(), params, topics
    finally:
        node.destroy_node()


# every launch file ---------------------------------------------------------------------------

def test_the_launch_files_exist_and_are_installed():
    assert {'robot.launch.py', 'sim.launch.py', 'camera.launch.py'} <= set(PARSED)
    for name in PARSED:
        assert f'share/{PACKAGE}/launch/{name}' in INSTALLED, f'setup.py does not install {name}'


@pytest.mark.parametrize('name', ids)
def test_compiles_and_defines_generate_launch_description(name):
    lf = PARSED[name]
    compile(lf.source, str(lf.path), 'exec')
    functions = {n.name: n for n in lf.tree.body if isinstance(n, ast.FunctionDef)}
    gen = functions.get('generate_launch_description')
    assert gen is not None and not gen.args.args, 'generate_launch_description() missing'
    returns = [n.value for n in ast.walk(gen) if isinstance(n, ast.Return)]
    assert returns and all(isinstance(r, ast.Call) and lf.callee(r)[1] == 'LaunchDescription'
                           for r in returns)


@pytest.mark.parametrize('name', ids)
def test_uses_only_existing_launch_api(name):
    lf = PARSED[name]
    for module, attr in lf.imports.values():
        top = module.split('.')[0]
        if top in ('launch', 'launch_ros'):
            assert module in LAUNCH_API and attr in LAUNCH_API[module], (
                f'{name}: {module}.{attr} is not launch API this test knows')
        else:
            assert top == PACKAGE or module in STDLIB_OK, f'{name}: imports {module}'
    for call in lf.calls():
        module, attr = lf.callee(call)
        allowed = LAUNCH_API.get(module, {}).get(attr)
        if allowed is not None:
            unknown = set(lf.kwargs(call)) - allowed
            assert not unknown, f'{name}: {attr}() has no keyword(s) {sorted(unknown)}'


def _loom_calls():
    out = []
    for name, lf in PARSED.items():
        for call in lf.calls():
            module, attr = lf.callee(call)
            if module and module.split('.')[0] == PACKAGE:
                out.append(pytest.param(name, call, module, attr,
                                        id=f'{name}:{attr}:{call.lineno}'))
    return out


@pytest.mark.parametrize('name, call, module, attr', _loom_calls())
def test_calls_into_the_package_match_its_signatures(name, call, module, attr):
    if module == f'{PACKAGE}.bag.record' and RECORDER_MISSING:
        pytest.skip(f'{module} is being written (nodes/recorder.py does not exist yet)')
    func = getattr(importlib.import_module(module), attr)
    assert not any(isinstance(a, ast.Starred) for a in call.args)
    inspect.signature(func).bind(*[None] * len(call.args),
                                 **dict.fromkeys(PARSED[name].kwargs(call)))


@pytest.mark.parametrize('name', ids)
def test_executables_packages_and_node_names(name):
    lf = PARSED[name]
    nodes = lf.nodes()
    assert nodes, f'{name} launches no node'
    for exe, call in nodes.items():
        kw = lf.kwargs(call)
        assert lf.text(kw['package']) == PACKAGE, exe
        assert exe in SCRIPTS, f'{name}: {exe} is not a console script in setup.py'
        if 'name' in kw:  # params files are keyed by node name: it must stay the node's own
            assert lf.text(kw['name']) == exe, f'{name}: {exe} renamed'


@pytest.mark.parametrize('name', ids)
def test_share_paths_exist_and_are_installed(name):
    lf = PARSED[name]
    paths = [p for p in (lf.share_path(c) for c in lf.calls('PathJoinSubstitution')) if p]
    for rel in paths:
        assert (ROOT / rel).is_file(), f'{name}: {rel} does not exist'
        assert INSTALLED.get(f'share/{PACKAGE}/{rel}') == ROOT / rel, (
            f'{name}: {rel} is not installed by setup.py data_files')


@pytest.mark.parametrize('name', ids)
def test_launch_arguments_declared_documented_and_used(name):
    lf = PARSED[name]
    declared = lf.arguments()
    used = {lf.text(c.args[0]) for c in lf.calls('LaunchConfiguration')}
    assert used <= set(declared), f'{name}: undeclared {sorted(used - set(declared))}'
    assert set(declared) <= used, f'{name}: unused {sorted(set(declared) - used)}'
    for arg, call in declared.items():
        kw = lf.kwargs(call)
        assert 'default_value' in kw and 'description' in kw, arg


@pytest.mark.ros
@pytest.mark.parametrize('name', ids)
def test_remaps_and_direct_parameters_exist_in_the_nodes(ros, name):
    lf = PARSED[name]
    for exe, call in lf.nodes().items():
        remaps = lf.remappings(call)
        params = lf.kwargs(call).get('parameters')
        dicts = [lf.resolve(p) for p in lf.resolve(params).elts] if params is not None else []
        dicts = [d for d in dicts if isinstance(d, ast.Dict)]
        if not remaps and not dicts:
            continue
        node_name, declared, topics = _node_interface(ros, exe)
        assert node_name == exe
        for source, _ in remaps:
            assert source in topics, f'{name}: {exe} has no topic {source!r} ({sorted(topics)})'
        for d in dicts:
            keys = {lf.text(k) for k in d.keys}
            assert keys <= declared, f'{name}: {exe} declares no {sorted(keys - declared)}'


# robot.launch.py -----------------------------------------------------------------------------

def test_robot_launch_for_a_jackal():
    lf = PARSED['robot.launch.py']
    args = lf.arguments()

    def default(arg):
        value = lf.kwargs(args[arg])['default_value']
        return lf.share_path(value) or lf.text(value)

    assert default('namespace') == 'j100_0001'
    assert default('params_file') == 'config/jackal.yaml'
    assert default('tracker_params') == 'config/trackers/libsurvive.yaml'
    assert default('odom_topic') == 'platform/odom/filtered'
    nodes = lf.nodes()
    assert set(nodes) == {'perception_emulator', 'avoidance'}
    for exe, call in nodes.items():
        kw = lf.kwargs(call)
        assert lf.launch_configuration(kw['namespace']) == 'namespace', exe
        files = [lf.launch_configuration(p) for p in lf.resolve(kw['parameters']).elts]
        assert files[0] == 'params_file', exe
        remaps = {src: lf.launch_configuration(dst) for src, dst in lf.remappings(call)}
        if exe == 'perception_emulator':
            assert files == ['params_file', 'tracker_params']
            assert remaps == {'robot/pose': 'robot_pose_topic',
                              'obstacle/pose': 'obstacle_pose_topic'}
        else:
            assert remaps == {'odom': 'odom_topic', 'estop': 'estop_topic',
                              'cmd_vel': 'cmd_vel_topic'}
    # Clearpath's e-stop state, relative (in the namespace); a twist_mux input of its own
    assert default('estop_topic') == 'platform/emergency_stop'
    assert default('cmd_vel_topic') == 'loom_avoid/cmd_vel'
    assert _shutdown_targets(lf) == {'perception_emulator', 'avoidance'}


def _shutdown_targets(lf):
    """Executables whose exit ends the launch (OnProcessExit -> Shutdown)."""
    by_call = {id(call): exe for exe, call in lf.nodes().items()}
    targets = set()
    for handler in lf.calls('OnProcessExit'):
        kw = lf.kwargs(handler)
        actions = [lf.callee(c)[1] for c in kw['on_exit'].elts]
        assert actions == ['Shutdown'], actions
        exe = by_call.get(id(lf.resolve(kw['target_action'])))
        assert exe is not None, f'{lf.path.name}: OnProcessExit target is not a launched node'
        targets.add(exe)
    for register in lf.calls('RegisterEventHandler'):  # every handler is registered
        assert lf.callee(register.args[0])[1] == 'OnProcessExit'
    assert len(lf.calls('RegisterEventHandler')) == len(lf.calls('OnProcessExit'))
    return targets


def test_camera_launch_replaces_the_emulator_by_camera_perception():
    lf = PARSED['camera.launch.py']
    args = lf.arguments()

    def default(arg):
        value = lf.kwargs(args[arg])['default_value']
        return lf.share_path(value) or lf.text(value)

    assert default('params_file') == 'config/jackal.yaml'
    assert default('camera_params') == 'config/cameras/front.yaml'
    assert default('odom_topic') == 'platform/odom/filtered'
    nodes = lf.nodes()
    assert set(nodes) == {'camera_perception', 'avoidance'}
    remaps = {exe: {src: lf.launch_configuration(dst) for src, dst in lf.remappings(call)}
              for exe, call in nodes.items()}
    assert remaps['camera_perception'] == {'camera/image_raw': 'image_topic',
                                           'camera/camera_info': 'camera_info_topic',
                                           'odom': 'odom_topic'}
    # the avoidance node as in robot.launch.py: same params file, same remaps
    assert remaps['avoidance'] == {'odom': 'odom_topic', 'estop': 'estop_topic',
                                   'cmd_vel': 'cmd_vel_topic'}
    files = [lf.launch_configuration(p)
             for p in lf.resolve(lf.kwargs(nodes['camera_perception'])['parameters']).elts]
    assert files == ['params_file', 'camera_params']
    assert _shutdown_targets(lf) == {'camera_perception', 'avoidance'}


@pytest.mark.ros
def test_camera_params_file_is_accepted_by_camera_perception(ros):
    from loom_avoid_ros.nodes.camera_perception import CameraPerceptionNode
    path = ROOT / 'config' / 'cameras' / 'front.yaml'
    values = yaml.safe_load(path.read_text())['/**/camera_perception']['ros__parameters']
    context, _ = ros
    node = CameraPerceptionNode(context=context, namespace='j100_0001',
                                cli_args=['--ros-args', '--params-file', str(path)])
    try:
        for name, value in values.items():
            assert node.get_parameter(name).value == value, name
        topics = {e.topic_name for e in node.subscriptions}
        assert {'/j100_0001/camera/image_raw', '/j100_0001/camera/camera_info',
                '/j100_0001/odom'} <= topics, topics
    finally:
        node.destroy_node()


# sim.launch.py -------------------------------------------------------------------------------

def test_sim_launch_runs_the_lockstep_loop():
    lf = PARSED['sim.launch.py']
    assert set(lf.nodes()) == {'sim', 'perception_emulator', 'avoidance', 'recorder'}
    assert lf.calls('node_parameters'), 'parameters must come from launcher.node_parameters'
    # the launch ends when the sim exits, and when a node the sim waits for dies
    assert _shutdown_targets(lf) == {'sim', 'perception_emulator', 'avoidance'}


def _flat_keys(mapping, prefix=''):
    for key, value in mapping.items():
        if isinstance(value, dict):
            yield from _flat_keys(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'


@pytest.mark.ros
def test_node_parameters_of_every_shipped_scenario_are_declared(ros):
    from loom_avoid_ros.core.scenario import builtin_scenarios, load_scenario
    from loom_avoid_ros.launcher import node_parameters

    declared = {exe: _node_interface(ros, exe)[1]
                for exe in ('sim', 'perception_emulator', 'avoidance')}
    for scenario_name, path in sorted(builtin_scenarios().items()):
        params = node_parameters(load_scenario(path), path, expected_subscribers=2,
                                 recorder_node='recorder', summary_path='/tmp/summary.json')
        assert set(params) == set(declared), scenario_name
        for exe, values in params.items():
            unknown = set(_flat_keys(values)) - declared[exe]
            assert not unknown, f'{scenario_name}: {exe} declares no {sorted(unknown)}'
        for exe in ('perception_emulator', 'avoidance'):
            assert params[exe]['use_sim_time'] is True and params[exe]['lockstep'] is True
