"""Read one ``dock evaluate`` bag into the run arrays of :mod:`dock_sim.evaluation`.

The metrics themselves are pure and live below the controller, in
:mod:`dock_sim.evaluation`; this module only touches a bag (and imports rclpy's
serialisation, lazily, through :class:`dock_bag.decoded.DecodedBag`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dock_common.units import JOINT_NAMES
from dock_sim.evaluation import RunData


def load_run(bag: str | Path, start_time: float) -> RunData:
    """Read one evaluation bag into :class:`RunData` (through
    :class:`dock_bag.decoded.DecodedBag`, which imports rclpy's serialisation)."""
    from dock_bag.decoded import DecodedBag
    from dock_common import topics

    js: dict[float, tuple[list[float], list[float]]] = {}
    od: dict[float, list[float]] = {}
    ds: list[tuple[float, list[int], float, float]] = []
    ld: list[tuple[float, list[float], list[float]]] = []
    phases: list[tuple[float, str]] = []
    joint_states, base_odom, damper_state, load, diagnostics = (
        topics.absolute(n)
        for n in (
            topics.JOINT_STATES,
            topics.BASE_ODOM,
            topics.DAMPER_STATE,
            topics.LOAD,
            topics.DIAGNOSTICS,
        )
    )
    for m in DecodedBag(bag).messages([joint_states, base_odom, damper_state, load, diagnostics]):
        msg = m.msg
        if m.topic == joint_states:
            order = [list(msg.name).index(n) for n in JOINT_NAMES]
            js[m.stamp] = ([msg.position[i] for i in order], [msg.velocity[i] for i in order])
        elif m.topic == base_odom:
            p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
            od[m.stamp] = [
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
        elif m.topic == damper_state:
            locks = list(msg.lock_state) or [0, 0, 0, 0]
            ds.append((m.stamp, [int(v) for v in locks], msg.dissipated_energy, msg.lock_energy))
        elif m.topic == load:
            f, tq = msg.wrench.force, msg.wrench.torque
            ld.append((m.stamp, [f.x, f.y, f.z], [tq.x, tq.y, tq.z]))
        elif m.topic == diagnostics:
            for st in msg.status:
                if st.name.startswith("controller_node"):
                    kv = {k.key: k.value for k in st.values}
                    if "phase" in kv and (not phases or phases[-1][1] != kv["phase"]):
                        phases.append((m.stamp, kv["phase"]))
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
        phases=phases,
    )


# ------------------------------------------------------------------ pure helpers
