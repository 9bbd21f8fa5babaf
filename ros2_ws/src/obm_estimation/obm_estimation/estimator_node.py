"""estimator_node: base-angle estimate from the rate gyro (obm_estimation's streaming estimator).

Each /obm/gyro sample is pushed into :class:`~obm_estimation.estimator.BaseEstimator` (the same
object the headless runner uses with ``base_source: estimator``) and the estimate is published on
/obm/base_estimate with the gyro sample's stamp. Non-finite readings are skipped and counted by the
estimator itself; the selected filters and the estimator status go to /diagnostics.
"""
from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from obm_msgs_py import convert, topics
from obm_msgs_py.nodeutil import Param, declare, run_node
from obm_msgs_py.qos import publisher_qos, subscription_qos
from obm_plant.scenario import read_scenario

from . import make_estimator

PARAMS = (
    Param("scenario", "", "scenario YAML path or name (its estimator: block and Ts are used)"),
    Param("diagnostics_period", 1.0, "diagnostics period [s of sample time]", lo=0.01, hi=3600.0),
)


def _warm_up(cfg: dict, dt: float) -> None:
    """Run a throwaway estimator through start-up, a model build and filtering on a synthetic roll, so
    every compiled kernel is loaded (or compiled, on a fresh checkout) before the first sample: in a
    single-process lockstep graph a kernel compiled mid-run would stall the executor past the
    plant's command timeout."""
    est = make_estimator(cfg, dt)
    t = np.arange(est.Nw + 1000) * dt
    est.run(0.2 * np.cos(2.0 * t) + 0.01 * np.sin(7.0 * t))


class EstimatorNode(Node):
    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "estimator_node"):
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides or [])
        self.cfg = declare(self, PARAMS)
        sc = read_scenario(self.cfg["scenario"] or None)
        self.estimator = make_estimator(sc.estimator, sc.Ts)
        _warm_up(sc.estimator, sc.Ts)
        self.samples = 0
        self.bad_inputs = 0
        self.last = None
        self._next_diag = 0
        self._diag_ns = convert.s_to_ns(self.cfg["diagnostics_period"])
        self.pub = self.create_publisher(topics.TOPICS[topics.BASE_ESTIMATE].msg_class, topics.BASE_ESTIMATE,
                                         publisher_qos(topics.BASE_ESTIMATE))
        self.pub_diag = self.create_publisher(topics.TOPICS[topics.DIAGNOSTICS].msg_class, topics.DIAGNOSTICS,
                                              publisher_qos(topics.DIAGNOSTICS))
        self.create_subscription(topics.TOPICS[topics.GYRO].msg_class, topics.GYRO, self._on_gyro,
                                 subscription_qos(topics.GYRO))

    def _on_gyro(self, msg) -> None:
        try:
            g = convert.parse_gyro(msg)
        except (ValueError, AttributeError):
            self.bad_inputs += 1
            return
        out = self.estimator.push(g.rate)
        self.last = out
        self.samples += 1
        self.pub.publish(convert.make_base_estimate(g.t_ns, out.qb, out.dqb))
        if g.t_ns >= self._next_diag:
            self._next_diag = g.t_ns + self._diag_ns
            self.pub_diag.publish(convert.make_diagnostics(
                g.t_ns, self.get_name(), "OK" if out.status in ("ok", "startup", "warmup") else "WARN", out.status,
                {"samples": self.samples, "selected": " ".join(map(str, out.selected)), "status": out.status,
                 "skipped_samples": out.n_skipped, "dropped_filters": out.n_dropped, "models": out.n_models,
                 "bad_inputs": self.bad_inputs}))


def main(argv=None) -> int:
    from obm_msgs_py.network import closed_by_default
    closed_by_default()                     # LOCALHOST discovery unless the environment says otherwise
    return run_node(EstimatorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
