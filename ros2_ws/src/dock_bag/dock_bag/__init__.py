"""rosbag2-compatible bags (MCAP storage) without rosbag2: schemas, writer, reader, repair.

Pure Python cores (no rclpy): :mod:`.schema` (message definitions as rosbag2 stores
them), :mod:`.writer` (:class:`BagWriter`), :mod:`.reader` (:class:`BagReader`) and
:mod:`.repair` (:func:`repair_bag`). The ROS side lives in
:mod:`dock_bag.recorder_node` and :mod:`dock_bag.player`.
"""

from .reader import BagError, BagMessage, BagReader, TopicInfo, describe_bag
from .repair import RepairReport, repair_bag
from .schema import DefinitionNotFoundError, MessageDefinition, message_definition
from .writer import BagWriteError, BagWriter, qos_profile

__all__ = [
    "BagError",
    "BagMessage",
    "BagReader",
    "BagWriteError",
    "BagWriter",
    "DefinitionNotFoundError",
    "MessageDefinition",
    "RepairReport",
    "TopicInfo",
    "describe_bag",
    "message_definition",
    "qos_profile",
    "repair_bag",
]
