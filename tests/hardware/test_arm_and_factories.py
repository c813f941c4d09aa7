"""The simulated arm against closed forms, the optional Franka adapters' import guard, and the
``open_gripper`` factory against the simulated WSG 50."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from letac.errors import ConfigError, DeviceError, InputError
from letac.hardware import open_gripper, parse_gripper_url
from letac.hardware.arm import Arm, ArmPose, FrankyArm, ImpedanceSession, PandaPyArm, SimulatedArm
from letac.hardware.wsg50.gripper import WSG50Gripper
from letac.hardware.wsg50.sim_server import WSG50SimServer
from letac.interfaces import Gripper
from letac.types import WidthCommand


class FakeClock:
    """Advances only when told (sleep_until jumps)."""

    def __init__(self) -> None:
        self.t = 0.0

    def now_s(self) -> float:
        return self.t

    def sleep_until(self, t_s: float) -> None:
        self.t = max(self.t, t_s)


def test_simulated_arm_is_an_arm_and_moves_in_distance_over_speed() -> None:
    clock = FakeClock()
    arm = SimulatedArm(ArmPose((0.0, 0.0, 0.0)), clock=clock)
    assert isinstance(arm, Arm)
    arm.move(ArmPose((0.3, 0.4, 0.0)), speed_m_s=0.25)  # 0.5 m at 0.25 m/s
    assert clock.t == pytest.approx(2.0)
    state = arm.state()
    assert state.pose.position_m == pytest.approx((0.3, 0.4, 0.0))
    assert state.velocity_m_s == (0.0, 0.0, 0.0)
    with pytest.raises(DeviceError):
        arm.move(ArmPose((0.0, 0.0, 0.0)), speed_m_s=10.0)


def test_impedance_step_response_matches_the_critically_damped_closed_form() -> None:
    clock = FakeClock()
    k, m = 400.0, 2.0
    arm = SimulatedArm(ArmPose((0.0, 0.0, 0.0)), clock=clock, mass_kg=m, dt_s=1e-4)
    session = arm.impedance(stiffness_n_m=k, damping_ratio=1.0)
    assert isinstance(session, ImpedanceSession)
    session.set_target(ArmPose((0.01, 0.0, 0.0)))
    omega = math.sqrt(k / m)
    for t in (0.05, 0.1, 0.2, 0.5):
        clock.t = t
        x = arm.state().pose.position_m[0]
        expected = 0.01 * (1.0 - (1.0 + omega * t) * math.exp(-omega * t))  # x(t) for zeta = 1
        assert x == pytest.approx(expected, abs=2e-5)
    session.close()
    with pytest.raises(DeviceError):
        session.set_target(ArmPose((0.0, 0.0, 0.0)))


def test_impedance_static_offset_is_force_over_stiffness() -> None:
    clock = FakeClock()
    arm = SimulatedArm(ArmPose((0.1, 0.2, 0.3)), clock=clock)
    with arm.impedance(stiffness_n_m=300.0) as session:
        arm.set_external_force((0.0, 6.0, 0.0))  # a 6 N load, like the leader arm's pull
        clock.t = 5.0
        y = arm.state().pose.position_m[1]
        assert y - 0.2 == pytest.approx(6.0 / 300.0, abs=1e-6)
        session.set_target(ArmPose((0.1, 0.25, 0.3)))
        clock.t = 10.0
        assert arm.state().pose.position_m[1] == pytest.approx(0.25 + 0.02, abs=1e-6)
    with pytest.raises(DeviceError):  # one session at a time, and no move during one
        s1 = arm.impedance()
        arm.impedance()
    with pytest.raises(DeviceError):
        arm.move(ArmPose((0.0, 0.0, 0.0)))
    s1.close()
    arm.stop()


def test_pose_validation() -> None:
    with pytest.raises(ConfigError):
        ArmPose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0))
    with pytest.raises(ConfigError):
        ArmPose((0.0, float("nan"), 0.0))


def test_franka_adapters_need_their_optional_packages(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "franky", None)  # makes `import franky` fail
    monkeypatch.setitem(sys.modules, "panda_py", None)
    with pytest.raises(DeviceError, match="letac\\[arm\\]"):
        FrankyArm("172.16.0.2")
    with pytest.raises(DeviceError, match="panda-py"):
        PandaPyArm("172.16.0.2")


def test_gripper_url_parsing() -> None:
    args = parse_gripper_url("wsg50://192.168.1.20:1000?timeout=0.5&mode=move&rate=25&speed=40")
    assert args["host"] == "192.168.1.20" and args["port"] == 1000
    assert (args["timeout_s"], args["mode"], args["rate_hz"], args["default_speed_mm_s"]) == (
        0.5,
        "move",
        25.0,
        40.0,
    )
    assert parse_gripper_url("wsg50://10.0.0.5")["port"] == 1000
    for bad in (
        "tcp://h:1",
        "wsg50://:1000",
        "wsg50://h:1?mode=fast",
        "wsg50://h:1?x=1",
        "wsg50://h:1?rate=0",
    ):
        with pytest.raises(InputError):
            parse_gripper_url(bad)


def test_open_gripper_drives_the_simulated_server(sim_server: WSG50SimServer, wait_for) -> None:
    host, port = sim_server.address
    gripper = open_gripper(f"wsg50://{host}:{port}?timeout=2&rate=50&speed=300")
    try:
        assert isinstance(gripper, WSG50Gripper) and isinstance(gripper, Gripper)
        gripper.command(WidthCommand(42.0))
        wait_for(lambda: abs(gripper.read_state().width_mm - 42.0) < 0.05, what="open_gripper goal")
        state = gripper.read_state()
        assert np.isfinite(state.time_s) and state.force_n == pytest.approx(0.0, abs=1e-6)
    finally:
        gripper.close()
    wait_for(lambda: sim_server.snapshot().connections_open == 0, what="announced close")
    assert not sim_server.snapshot().fast_stop


def test_open_gripper_unreachable_is_a_device_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(DeviceError, match="cannot reach"):
        open_gripper(f"wsg50://127.0.0.1:{port}?timeout=0.5")
