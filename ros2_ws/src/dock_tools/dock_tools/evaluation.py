"""Read one ``dock evaluate`` bag into the run arrays of :mod:`dock_sim.evaluation`.

The metrics themselves are pure and live below the controller, in
:mod:`dock_sim.evaluation`; this module only touches a bag (and imports rclpy's
serialisation, lazily, through :class:`dock_bag.decoded.DecodedBag`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dock_common.units import JOINT_NAMES
from dock_sim.evaluation import RunData


def load_run(bag: str | Path, start_time: float) -> RunData:
    """Read one evaluation bag into :class:`RunData` (through
    :class:`dock_bag.decoded.DecodedBag`, which imports rclpy's serialisation): the
    messages of the five topics collected by :class:`_Collected`, then stacked into
    arrays by stamp (:meth:`_Collected.run_data`)."""
    from dock_bag.decoded import DecodedBag

    collected = _Collected()
    for m in DecodedBag(bag).messages(list(collected.topics)):
        collected.add(m.topic, m.stamp, m.msg)
    return collected.run_data(start_time)


class _Collected:
    """The messages of one evaluation bag that the metrics read, by topic: joint states,
    base odometry, damper state, the external load and controller_node's phases."""

    def __init__(self) -> None:
        from dock_common import topics

        self.js: dict[float, tuple[list[float], list[float]]] = {}
        self.od: dict[float, list[float]] = {}
        self.ds: list[tuple[float, list[int], float, float]] = []
        self.ld: list[tuple[float, list[float], list[float]]] = []
        self.phases: list[tuple[float, str]] = []
        self.topics = {
            topics.absolute(topics.JOINT_STATES): self._joint_states,
            topics.absolute(topics.BASE_ODOM): self._base_odom,
            topics.absolute(topics.DAMPER_STATE): self._damper_state,
            topics.absolute(topics.LOAD): self._load,
            topics.absolute(topics.DIAGNOSTICS): self._diagnostics,
        }

    def add(self, topic: str, stamp: float, msg: Any) -> None:
        self.topics[topic](stamp, msg)

    def _joint_states(self, stamp: float, msg: Any) -> None:
        order = [list(msg.name).index(n) for n in JOINT_NAMES]
        self.js[stamp] = ([msg.position[i] for i in order], [msg.velocity[i] for i in order])

    def _base_odom(self, stamp: float, msg: Any) -> None:
        p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        self.od[stamp] = [
            o.w,
            o.x,
            o.y,
            o.z,
            p.x,
            p.y,
            p.z,
            tw.linear.x,
            tw.linear.y,
            tw.linear.z,
            tw.angular.x,
            tw.angular.y,
            tw.angular.z,
        ]

    def _damper_state(self, stamp: float, msg: Any) -> None:
        locks = list(msg.lock_state) or [0, 0, 0, 0]
        self.ds.append((stamp, [int(v) for v in locks], msg.dissipated_energy, msg.lock_energy))

    def _load(self, stamp: float, msg: Any) -> None:
        f, tq = msg.wrench.force, msg.wrench.torque
        self.ld.append((stamp, [f.x, f.y, f.z], [tq.x, tq.y, tq.z]))

    def _diagnostics(self, stamp: float, msg: Any) -> None:
        for st in msg.status:
            if st.name.startswith("controller_node"):
                kv = {k.key: k.value for k in st.values}
                if "phase" in kv and (not self.phases or self.phases[-1][1] != kv["phase"]):
                    self.phases.append((stamp, kv["phase"]))

    def run_data(self, start_time: float) -> RunData:
        """The collected messages as arrays by stamp."""
        js, od, ds, ld = self.js, self.od, self.ds, self.ld
        jt = np.array(sorted(js))
        ot = np.array(sorted(od))
        jq = np.array([js[t][0] for t in jt]).reshape(-1, 4)
        jv = np.array([js[t][1] for t in jt]).reshape(-1, 4)
        oa = np.array([od[t] for t in ot]).reshape(-1, 13)
        ds.sort(key=lambda r: r[0])
        ld.sort(key=lambda r: r[0])
        return RunData(
            start_time=float(start_time),
            js_t=jt,
            q=jq,
            qd=jv,
            odom_t=ot,
            quat=oa[:, 0:4],
            pos=oa[:, 4:7],
            v_body=oa[:, 7:10],
            w_body=oa[:, 10:13],
            ds_t=np.array([r[0] for r in ds]),
            lock_state=np.array([r[1] for r in ds], dtype=int).reshape(-1, 4),
            dissipated=np.array([r[2] for r in ds]),
            lock_energy=np.array([r[3] for r in ds]),
            load_t=np.array([r[0] for r in ld]),
            force=np.array([r[1] for r in ld]).reshape(-1, 3),
            torque=np.array([r[2] for r in ld]).reshape(-1, 3),
            phases=self.phases,
        )
