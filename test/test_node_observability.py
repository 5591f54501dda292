"""avoidance diagnostics and markers: levels for stale data and unproven gains."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from visualization_msgs.msg import Marker, MarkerArray

from conftest import spin_until
from rosutil import Collector
from test_node_avoidance import Rig

pytestmark = pytest.mark.ros
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def levels(rig):
    return {s.name.split(': ')[1]: s.level for s in rig.node.diagnostics(rig.t)}


def test_levels_for_normal_stale_perception_stale_odometry(ros):
    rig = Rig(ros, perception_timeout=0.1, odometry_timeout=0.1)
    rig.tick()
    assert set(levels(rig).values()) == {OK}
    rig.tick(perception=(0.0, 0.0, -0.5))
    assert levels(rig)['perception'] == OK
    for _ in range(8):
        rig.tick()
    got = levels(rig)
    assert got['perception'] == ERROR and got['control'] == ERROR
    for _ in range(8):
        rig.tick(odom=False, perception=(0.0, 0.0, -0.5))
    assert levels(rig)['odometry'] == ERROR


def test_unproven_gains_warn_and_rejected_inputs_warn(ros):
    rig = Rig(ros, omega=1.7, allow_unproven_gains=True)
    rig.tick()
    status = {s.name.split(': ')[1]: s for s in rig.node.diagnostics(rig.t)}
    assert status['gains'].level == WARN and 'eq. omega' in status['gains'].message
    rig.tick(perception=(float('nan'), 0.0, -0.5))
    assert levels(rig)['inputs'] == WARN
    assert levels(rig)['inputs'] == OK          # reported once, then quiet again


def test_diagnostics_and_markers_are_published(ros):
    rig = Rig(ros, diagnostics_period=0.1)
    diag = Collector(rig.test, DiagnosticArray, '/diagnostics')
    markers = Collector(rig.test, MarkerArray, 'avoidance/markers')
    spin_until(rig.executor, lambda: diag.sub.get_publisher_count()
               and markers.sub.get_publisher_count(), 10)
    for _ in range(10):
        rig.tick(perception=(0.3, 0.0, -0.5))
    spin_until(rig.executor, lambda: len(diag) >= 1 and len(markers) >= 1, 5)
    names = {s.name for s in diag.last.status}
    assert names == {f'avoidance: {n}' for n in ('perception', 'control', 'gains', 'odometry',
                                                   'inputs', 'estop', 'mission')}
    assert {s.hardware_id for s in diag.last.status} == {'/'}     # the namespace (root here)
    kinds = {m.id: m for m in markers.last.markers}
    assert kinds[0].type == Marker.ARROW and kinds[0].action == Marker.ADD
    assert kinds[0].header.frame_id == 'map' and len(kinds[0].points) == 2
    assert kinds[2].type == Marker.CYLINDER and kinds[2].scale.x == pytest.approx(1.0)
    assert 'AVOIDING' in kinds[3].text


def test_hardware_id_parameter_and_estop_publishers(ros):
    rig = Rig(ros, hardware_id='j100-0001', estop_required=True)
    rig.tick()
    status = {s.name.split(': ')[1]: s for s in rig.node.diagnostics(rig.t)}
    assert {s.hardware_id for s in status.values()} == {'j100-0001'}
    # the Rig's own (reliable) e-stop publisher is connected: OK, with its count
    assert status['estop'].level == OK and rig.node.estop_publishers == 1
    rig.test.destroy_publisher(rig.estop)
    spin_until(rig.executor, lambda: rig.node.estop_publishers == 0, 5)
    status = {s.name.split(': ')[1]: s for s in rig.node.diagnostics(rig.t)}
    assert status['estop'].level == WARN and 'no e-stop publisher' in status['estop'].message


def test_perception_frame_name_accident_is_refused_by_the_node(ros):
    # vive_ros2's default frame odom against the Jackal's odom: the tracker's child frame
    # (tracker_link) is not the odometry's (base_link), so the pairing is a name accident
    rig = Rig(ros, tracker_child_frame='tracker_link')
    rig.tick()
    rig.tick(perception=(0.0, 0.0, -0.5), frame='map')   # Rig odometry is in 'map'
    assert rig.node.rejected.get('perception_frame_name_accident') == 1
    assert rig.engaged.last.data is False
