"""Topic, service and frame names of the suite (the one place they are spelled).

Sensors (what the real mechanism has, sim_node publishes, controller_node reads):
the three rotary encoders and the Slide-Z linear displacement sensor. Ground truth
for tools and plots: ``/joint_states`` and the base odometry. Commands flow back
from the controller on ``DAMPER_COMMAND``.

The names are relative: every node resolves them in its own namespace, so
``--ros-args -r __ns:=/chaser`` moves a whole suite (``/chaser/joint_states``,
``/chaser/dock/start_scenario``, ``/chaser/clock``, ...) and two suites share one ROS
domain without crosstalk. In the root namespace they are the usual ``/joint_states``,
``/dock/...``; :func:`absolute` gives the name a node in a namespace uses (what a bag
recorded there holds). Nodes with ``use_sim_time`` in a namespace follow its clock with
``-r /clock:=<ns>/clock`` (``dock up -n <ns>`` passes that).
"""

from __future__ import annotations

CLOCK = "clock"  # rosgraph_msgs/Clock, simulated time
ENCODER_GYRO_X = "dock/encoders/gyro_x"  # dock_msgs/EncoderReading
ENCODER_GYRO_Y = "dock/encoders/gyro_y"  # dock_msgs/EncoderReading
ENCODER_GYRO_Z = "dock/encoders/gyro_z"  # dock_msgs/EncoderReading
ENCODERS = (ENCODER_GYRO_X, ENCODER_GYRO_Y, ENCODER_GYRO_Z)
SLIDE_DISPLACEMENT = "dock/slide_z/displacement"  # dock_msgs/LinearDisplacement
JOINT_STATES = "joint_states"  # sensor_msgs/JointState, ground truth x4..x6, x10
BASE_ODOM = "dock/base/odom"  # nav_msgs/Odometry, base frame origin, ground truth
TARGET_ODOM = "dock/target/odom"  # nav_msgs/Odometry, the docking target (Section 6)
LOAD = "dock/load"  # geometry_msgs/WrenchStamped, external load on segment 5
DAMPER_COMMAND = "dock/damper_command"  # dock_msgs/DamperCommand (controller → sim)
DAMPER_STATE = "dock/damper_state"  # dock_msgs/DamperState
SCENARIO_EVENT = "dock/scenario"  # dock_msgs/ScenarioEvent
DIAGNOSTICS = "diagnostics"  # diagnostic_msgs/DiagnosticArray
OPTIMIZATION_PROGRESS = "optimize_stiffness/progress"  # dock_msgs/OptimizationProgress
MARKERS = "dock/markers"  # visualization_msgs/MarkerArray, 3-D scene in "world"
ROBOT_DESCRIPTION = "robot_description"  # std_msgs/String, URDF (transient local)
TF = "/tf"  # tf2_msgs/TFMessage, moving frames (absolute, as every TF tool expects)
TF_STATIC = "/tf_static"  # tf2_msgs/TFMessage, fixed offsets (transient local)

START_SCENARIO = "dock/start_scenario"  # dock_msgs/srv/StartScenario
RELEASE_LOCKS = "dock/release_locks"  # std_srvs/srv/Trigger (controller_node)
OPTIMIZE_STIFFNESS = "optimize_stiffness"  # dock_msgs/srv/OptimizeStiffness
OPTIMIZE_STIFFNESS_CANCEL = "optimize_stiffness/cancel"  # std_srvs/srv/Trigger

#: History depth of the lock-step topics (sim_node's samples, the controller's commands):
#: 3,000 ticks, 30 s of 100 Hz samples, three default ``dock evaluate`` runs (10 s), so a
#: reader that falls behind (the recorder) loses no sample of a run however far it lags.
LOCKSTEP_HISTORY_DEPTH = 3000

# Frames (REP 103): the inertial frame OXYZ and the five segment frames O_k X_k Y_k Z_k.
FRAME_INERTIAL = "world"
FRAME_BASE = "base_link"  # segment 1: base with gyro frame 1
FRAME_GYRO_2 = "gyro_frame_2"  # child of the Gyro-X joint
FRAME_GYRO_3 = "gyro_frame_3"  # child of the Gyro-Y joint
FRAME_SLIDING_1 = "sliding_frame_1"  # child of the Gyro-Z joint
FRAME_SLIDING_2 = "sliding_frame_2"  # child of the Slide-Z joint
FRAME_TARGET = "target"  # the docking target's body frame
JOINT_FRAMES = (FRAME_GYRO_2, FRAME_GYRO_3, FRAME_SLIDING_1, FRAME_SLIDING_2)


def absolute(name: str, namespace: str = "/") -> str:
    """The fully qualified form of a suite name in ``namespace`` (default: the root).

    ``absolute(JOINT_STATES)`` is ``/joint_states``; ``absolute(LOAD, "/chaser")`` is
    ``/chaser/dock/load``. Names that already start with ``/`` are returned unchanged.
    """
    if name.startswith("/"):
        return name
    return namespace.rstrip("/") + "/" + name
