"""analyser_node: a real rclpy node fed over DDS; live document and final report."""

from __future__ import annotations

import json

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from stewart_emulator.core.model import Model  # noqa: E402
from stewart_emulator.ros import conversions as cv  # noqa: E402
from stewart_emulator.ros.analyser_node import DF_TOPIC, AnalyserNode  # noqa: E402
from test.analysis.simdata import simulate  # noqa: E402
from test.ros.helpers import ros_context, spin_until  # noqa: E402


def test_live_describing_function_and_report(tmp_path):
    run = simulate(Model.reduced(5.0, 0.059), "heave", rate_hz=50.0, n_periods=3)
    with ros_context() as (ctx, ex, add):
        node = add(AnalyserNode(context=ctx, parameter_overrides=[
            Parameter("output_type", value="pose"),
            Parameter("output_topic", value="/test/pose"),
            Parameter("update_s", value=3600.0),
            Parameter("fb_hz", value=5.0),
            Parameter("report_dir", value=str(tmp_path / "rep"))]))
        src = add(rclpy.create_node("src", context=ctx))
        pub_in = src.create_publisher(PoseStamped, "/stewart/setpoint", 1000)
        pub_out = src.create_publisher(PoseStamped, "/test/pose", 1000)
        got: list[str] = []
        src.create_subscription(String, DF_TOPIC, lambda m: got.append(m.data), 10)
        assert spin_until(ex, lambda: pub_in.get_subscription_count() > 0
                          and pub_out.get_subscription_count() > 0, 10.0)
        n = run.t_s.shape[0]
        for a in range(0, n, 250):
            b = min(n, a + 250)
            for i in range(a, b):
                pub_in.publish(cv.pose_to_msg(100.0 + run.t_s[i], run.u[i], "platform_neutral"))
                pub_out.publish(cv.pose_to_msg(100.0 + run.t_s[i], run.pos[i],
                                               "platform_neutral"))
            assert spin_until(ex, lambda: len(node._out.t) >= b and len(node._in.t) >= b, 10.0)
        node.update()
        assert node.last_error == "" and node.updates == 1
        assert spin_until(ex, lambda: bool(got), 5.0)
        doc = json.loads(got[0])
        assert doc["dof"] == "heave" and doc["n_periods"] >= 2
        assert abs(doc["fits"]["delay_given_fb"]["tau_s"] - 0.059) < 0.002
        assert doc["window"]["t1_s"] > doc["window"]["t0_s"]
        assert node._status()["tau_ms"] == pytest.approx(59.0, abs=2.0)
        # without a known fb (the node's default) the fit is stored as delay_fitted_fb
        fit = node.last_doc["fits"].pop("delay_given_fb")
        node.last_doc["fits"]["delay_fitted_fb"] = fit
        assert node._status()["tau_ms"] == pytest.approx(59.0, abs=2.0)
        node.close()
    assert (tmp_path / "rep" / "index.html").is_file()
    final = json.loads((tmp_path / "rep" / "analysis.json").read_text())
    assert final["n_periods"] >= 2  # the first may go as a start-up transient
    assert np.isfinite(final["noise_ratio"])
