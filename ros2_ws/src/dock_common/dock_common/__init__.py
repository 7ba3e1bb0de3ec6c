"""dock_common: the layer every dock node and command shares (say a thing once).

Pure modules (no rclpy): :mod:`~dock_common.topics` (topic, service and frame names),
:mod:`~dock_common.units` (the paper's units ↔ SI), :mod:`~dock_common.paper_tables`
(the paper's Tables 1 to 9 and the Section 5.1 load in SI), :mod:`~dock_common.params`
(declarative parameters: rules, descriptors' ranges, validation, YAML, typed frozen
settings), :mod:`~dock_common.rotation` (quaternion rotation), :mod:`~dock_common.proc`
(process-group start/stop) and :mod:`~dock_common.stamps` (time ↔
builtin_interfaces/Time). With rclpy: :mod:`~dock_common.node` (:class:`DockNode`, the
parameter-owning node base, and :func:`main`, the entry point).

A new node is its parameters and its callbacks, nothing else::

    from dataclasses import dataclass

    from std_msgs.msg import Float64

    from dock_common.node import DockNode, main
    from dock_common.params import ParameterSet, one_of, param, scalar


    @dataclass(frozen=True)
    class Settings:
        rate: float = param(10.0, "Publish rate [Hz].", scalar(0.1, 1000.0))
        unit: str = param("rad", "Unit of the output.", one_of("rad", "deg"))


    PARAMETERS = ParameterSet(Settings, node="echo_node")


    class EchoNode(DockNode[Settings]):
        def __init__(self) -> None:
            super().__init__("echo_node", PARAMETERS)
            self.pub = self.create_publisher(Float64, "out", 10)
            self.timer = self.create_timer(1.0 / self.settings.rate, self.on_timer)

        def on_timer(self) -> None:
            self.pub.publish(Float64(data=1.0 if self.settings.unit == "rad" else 57.3))

        def on_parameters_changed(self, changed: frozenset[str], before: Settings) -> None:
            if "rate" in changed:
                self.timer.timer_period_ns = int(1e9 / self.settings.rate)


    if __name__ == "__main__":
        raise SystemExit(main(EchoNode, name="echo_node", parameters=PARAMETERS))

That node declares both parameters with descriptors (the rate's range shows in
``ros2 param describe``), exits with code 2 and a reason naming the parameter for a bad
start-up value (``-p rate:=0.0``: rclpy's range check, "Parameter rate out of range
Min: 0.1, Max: 1000.0"; ``-p unit:=furlong``: "echo_node: invalid parameter unit: must
be one of ['rad', 'deg'], got 'furlong'"), refuses ``ros2 param set /echo_node unit
furlong`` with that reason and keeps running, prints its parameter file for
``--print-params-yaml`` and stops cleanly on Ctrl-C. tests/graph/test_dock_common_node.py
runs exactly this example.
"""
