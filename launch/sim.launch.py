"""The simulated loop in lockstep: sim + perception_emulator + avoidance (+ recorder).

    ros2 launch loom_avoid_ros sim.launch.py scenario:=paper_scenario_1 out_dir:=sim_out

The launch file version of ``python -m loom_avoid_ros demo``: the parameters of every node
come from :func:`loom_avoid_ros.launcher.node_parameters` for the scenario (``use_sim_time``
and ``lockstep`` for perception_emulator and avoidance, the scenario's law, controller,
camera and mission), written to ``<out_dir>/params.yaml`` as the demo does. The sim owns
``/clock``, waits for the other nodes, runs the scenario to its end and writes
``<out_dir>/summary.json``; when it exits, the launch shuts down. With ``record:=true`` the
recorder writes the run to ``<out_dir>/bag`` (MCAP). If perception_emulator or avoidance exits
first, the launch shuts down too (the sim would otherwise wait for them).
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'loom_avoid_ros'


def _is_true(text):
    return text.strip().lower() in ('true', '1', 'yes', 'on')


def _loop(context):
    # Imported here: the package is on the path once the workspace is sourced.
    from loom_avoid_ros.core.scenario import load_scenario, resolve_scenario
    from loom_avoid_ros.launcher import node_parameters, write_params_file

    scenario_path = resolve_scenario(LaunchConfiguration('scenario').perform(context)).resolve()
    out_dir = Path(LaunchConfiguration('out_dir').perform(context)).expanduser().resolve()
    record = _is_true(LaunchConfiguration('record').perform(context))
    out_dir.mkdir(parents=True, exist_ok=True)
    parameters = node_parameters(load_scenario(scenario_path), scenario_path,
                                 expected_subscribers=2 if record else 1,
                                 recorder_node='recorder' if record else '',
                                 summary_path=str(out_dir / 'summary.json'))
    params_file = str(write_params_file(out_dir / 'params.yaml', parameters))

    actions = []
    if record:
        from loom_avoid_ros.bag.record import recorder_arguments
        actions.append(Node(package=PACKAGE, executable='recorder', output='screen',
                            arguments=[str(a) for a in recorder_arguments(out_dir / 'bag')]))
    perception = Node(package=PACKAGE, executable='perception_emulator',
                      name='perception_emulator', output='screen', parameters=[params_file])
    avoidance = Node(package=PACKAGE, executable='avoidance', name='avoidance',
                     output='screen', parameters=[params_file])
    sim = Node(package=PACKAGE, executable='sim', name='sim', output='screen',
               parameters=[params_file])
    actions += [perception, avoidance, sim]
    actions.append(RegisterEventHandler(OnProcessExit(
        target_action=sim, on_exit=[Shutdown(reason='the sim finished the scenario')])))
    actions.append(RegisterEventHandler(OnProcessExit(
        target_action=perception, on_exit=[Shutdown(reason='perception_emulator exited')])))
    actions.append(RegisterEventHandler(OnProcessExit(
        target_action=avoidance, on_exit=[Shutdown(reason='avoidance exited')])))
    return actions


def generate_launch_description():
    """Declare the arguments; the nodes are made once the scenario is known."""
    return LaunchDescription([
        DeclareLaunchArgument(
            'scenario', default_value='paper_scenario_1',
            description='scenario YAML file, or the name of a shipped scenario'),
        DeclareLaunchArgument(
            'out_dir', default_value='sim_out',
            description='folder for params.yaml, summary.json and the bag'),
        DeclareLaunchArgument(
            'record', default_value='true',
            description='record the run to <out_dir>/bag with the recorder node'),
        OpaqueFunction(function=_loop),
    ])
