"""Pure-numpy core of loom_avoid_ros: importable without rclpy.

Geometry and angles, the camera model, the paper's law (eq. ``ca_control``) and its conditions,
the controller a robot runs, the tracking controller and trajectories, unicycle and obstacle
models, scenarios and the closed-loop simulation.
"""

from .angles import quaternion_from_yaw, wrap_angle, yaw_from_quaternion
from .batch import BatchSummary, simulate_batch
from .controller import (ControlInputs, ControlOutput, ControllerConfig, ControllerState,
                         Engagement, Mode, SideRule, SpeedPolicy, controller_step, initial_state)
from .errors import BagError, LoomAvoidError, ParameterError, ScenarioError
from .geometry import LosGeometry, loom_from_range, los_geometry
from .law import raw_side, u_ca, u_ca_magnitude
from .metrics import SUMMARY_KEYS, format_summary, json_safe, summarize
from .obstacles import (BoundedRandom, ConstantVelocity, ObstacleModel, ObstacleState, Pursuit,
                        WaypointFollower, ZigZag)
from .params import PAPER_PARAMS, AvoidanceParams, Condition
from .reference import ReferenceResult, run_reference
from .multi_threat import SelectionConfig, SelectionRule
from .perception import (Measurement, MultiPerception, PerceptionConfig, PerceptionModel, Reason,
                         VelocityEstimator)
from .scenario import (NamedObstacle, Scenario, dump_scenario, load_scenario, resolve_scenario,
                       scenario_from_mapping)
from .simulate import ControlLoop, OdometryDifferentiator, SimResult, simulate
from .tracking import (LineTrajectory, PolynomialTrajectory, TrackingGains, Trajectory,
                       WaypointTrajectory, path_distance, tracking_command)
from .unicycle import JACKAL_LIMITS, RobotLimits, UnicycleState, robot_step, unicycle_step

__all__ = [
    'AvoidanceParams', 'BagError', 'BatchSummary', 'BoundedRandom', 'Condition',
    'ConstantVelocity',
    'ControlInputs', 'ControlLoop', 'ControlOutput', 'ControllerConfig', 'ControllerState',
    'Engagement', 'JACKAL_LIMITS', 'LineTrajectory', 'LoomAvoidError', 'LosGeometry',
    'Measurement', 'Mode', 'MultiPerception', 'NamedObstacle', 'ObstacleModel',
    'ObstacleState', 'OdometryDifferentiator',
    'PAPER_PARAMS', 'ParameterError', 'PerceptionConfig', 'PerceptionModel',
    'PolynomialTrajectory', 'Pursuit', 'Reason', 'ReferenceResult', 'RobotLimits',
    'SUMMARY_KEYS', 'Scenario',
    'ScenarioError', 'SelectionConfig', 'SelectionRule', 'SideRule', 'SimResult', 'SpeedPolicy',
    'TrackingGains', 'Trajectory',
    'UnicycleState', 'VelocityEstimator', 'WaypointFollower', 'WaypointTrajectory', 'ZigZag',
    'controller_step', 'dump_scenario', 'format_summary', 'initial_state', 'json_safe',
    'load_scenario', 'loom_from_range', 'los_geometry', 'path_distance', 'quaternion_from_yaw',
    'raw_side', 'resolve_scenario', 'robot_step', 'run_reference', 'scenario_from_mapping',
    'simulate', 'simulate_batch',
    'summarize', 'tracking_command', 'u_ca', 'u_ca_magnitude', 'unicycle_step', 'wrap_angle',
    'yaw_from_quaternion',
]
