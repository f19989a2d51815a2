"""The controller counts what a quad-X vehicle's mixer makes of its commands, for the ground
stations (runtime.saturation), exactly as the vehicle does in lockstep."""

from __future__ import annotations

import pytest

from base.loop import VehicleState
from flightctl.app import Controller, ControllerOptions
from link import actuator_controls
from link.messages import MIXER_SATURATION_NAMES
from link.pair import PairPorts
from link.udp import free_base_port, free_port
from plant.actuators import (
    FLAG_ROLL_PITCH_REDUCED,
    FLAG_ROTOR_SATURATED,
    FLAG_THRUST_MOVED,
    FLAG_YAW_REDUCED,
    ActuatorModel,
    actuate,
    hover_rotors,
)
from plant.dynamics import pack, unpack
from runtime.config import build
from runtime.saturation import MixerWatch


def test_ideal_actuators_have_no_mixer_to_watch() -> None:
    assert MixerWatch.of(build({}).vehicle) is None


def test_the_controllers_count_is_the_vehicles_own() -> None:
    """The iris with the paper's gains from the Section V start saturates (review: rotors and
    all three policy steps); the controller's shares, sent as NAMED_VALUE_FLOAT, are the
    shares of the vehicle's own mixer flags over the same periods."""
    config = build({"vehicle": {"preset": "iris"}, "tracker": {"tuning": "paper"}}, duration_s=1.0)
    ports = PairPorts.from_base(free_base_port(), gcs_out=free_port())
    c = Controller(config, ControllerOptions(ports=ports))
    c.armed = True
    v = config.vehicle
    model, act = v.model(), ActuatorModel.from_params(v)
    ic = config.initial
    x, rotors = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b), hover_rotors(v)
    bits = (*FLAG_ROTOR_SATURATED, FLAG_YAW_REDUCED, FLAG_THRUST_MOVED, FLAG_ROLL_PITCH_REDUCED)
    counts = [0] * len(bits)
    try:
        for k in range(config.n_steps):
            c.send_command(c.control(k * config.control_period_us, VehicleState(*unpack(x))))
            command = actuator_controls.command_roundtrip(c.last_command, c.scale)
            x, rotors, _, _, flags = actuate(
                x, rotors, command.thrust_n, command.torque_b_nm, model, act, v.physics_dt_s,
                config.substeps,
            )  # fmt: skip
            for i, bit in enumerate(bits):
                counts[i] += (flags & bit) != 0
    finally:
        c.link.close()
        if c.gcs is not None:
            c.gcs.close()
    watch = c.mixer_watch
    assert watch is not None and watch.periods == config.n_steps
    shares = watch.shares()
    assert list(shares) == list(MIXER_SATURATION_NAMES)
    assert [shares[n] for n in MIXER_SATURATION_NAMES] == pytest.approx(
        [n / config.n_steps for n in counts], abs=0.0
    )
    assert min(shares.values()) > 0.0  # every rotor and every policy step saturated
