"""The plant node's 3-D view: ``/paduav/visualization``, ``/tf`` and ``/robot_description``.

A mixin of :class:`paduav_sim.plant_node.PlantNode`; the messages are built by
:mod:`paduav_sim.visualization` from the TRUE state (never the noisy measurement) at
``nodes.plant.visualization_rate`` (sim time), after ``/clock``, and only while a topic has a
subscriber (RViz, Foxglove's bridge, the recorder), so a run nobody watches pays nothing:

- ``/paduav/visualization`` (visualization_msgs/MarkerArray, in ``world``): body, subplanes,
  thrust arrows, and the scenario's reference position and body x axis. Every installation
  has visualization_msgs, and the markers need no TF.
- ``/tf`` (tf2_msgs/TFMessage): ``world -> base_link`` and, with ``nodes.plant.tf_joints``,
  ``base_link -> subplane1/2``; only where tf2_msgs is installed (a ROS installation: it is not
  on PyPI). With ``tf_joints: false`` the joint transforms are left to
  ``robot_state_publisher`` fed with ``/paduav/sim/ground_truth/joint_states`` (joint names
  ``beta1``, ``beta2`` as in the URDF).
- ``/robot_description`` (std_msgs/String, latched): the URDF made from the plant's own
  vehicle parameters (:func:`paduav_sim.visualization.urdf`), published once at start-up.
"""

from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from paduav_control.nodes.topics import data_qos, run_status_qos, TOPICS

from . import visualization as vis

TF_DEPTH = 100   # the depth tf2's own broadcasters use


class PlantVisualization:
    """Publishers and the per-step hook of the plant's 3-D view (see the module docstring)."""

    def _init_visualization(self):
        """Create the publishers and publish the URDF (latched); call once in ``__init__``."""
        rate = float(self.p('nodes.plant.visualization_rate'))
        self._vis_every = max(1, round(1.0 / (rate * self.dt))) if rate > 0.0 else 0
        self._vis_reference = self.scn.reference   # the validated FlatTrajectory
        self._arm = float(self.params.vehicle.arm_length)
        self._pub_markers = self.create_publisher(MarkerArray, TOPICS['visualization'],
                                                  data_qos(10))
        self._pub_tf = None
        if vis.TFMessage is not None:
            self._pub_tf = self.create_publisher(vis.TFMessage, TOPICS['tf'],
                                                 data_qos(TF_DEPTH))
        # the same latched profile as run_finished: a late RViz or recorder still gets it
        self._pub_description = self.create_publisher(String, TOPICS['robot_description'],
                                                      run_status_qos())
        self._pub_description.publish(vis.robot_description(self.params.vehicle))
        self.get_logger().info(
            f'3-D view: {TOPICS["visualization"]} (MarkerArray) and '
            + (f'{TOPICS["tf"]}' if self._pub_tf else 'no /tf (tf2_msgs is not installed)')
            + f' at {rate:g} Hz sim time while subscribed; {TOPICS["robot_description"]}')

    def _publish_visualization(self, ns):
        """Publish markers and TF of the true state at step ``self.k`` (stamp ``ns``).

        Not part of the step's messages: a re-sent step does not send them again.
        """
        if not self._vis_every or self.k % self._vis_every:
            return
        markers = self._pub_markers.get_subscription_count() > 0
        tf = self._pub_tf is not None and self._pub_tf.get_subscription_count() > 0
        if not (markers or tf):
            return
        p, _, q, _, beta, _ = self.world.state_lists()
        if markers:
            T1, T2, _, _ = self.world.commanded_lists()
            ref = self._vis_reference.sample(self.world.t)
            self._pub_markers.publish(vis.marker_array(
                ns, p, q, beta, (T1, T2), self._arm, reference=(ref.p, ref.theta, ref.psi)))
        if tf:
            self._pub_tf.publish(vis.tf_message(
                ns, p, q, beta, self._arm, joints=self.p('nodes.plant.tf_joints')))
