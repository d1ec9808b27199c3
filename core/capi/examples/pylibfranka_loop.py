#!/usr/bin/env python3
"""The softcatch core in a libfranka control loop: pylibfranka 0.21.3 (libfranka itself) for
the robot, the core through its C ABI (libsoftcatch.so) with ctypes.

    python pylibfranka_loop.py --robot 127.0.0.1 --lib target/release/libsoftcatch.so \\
        [--duration 5] [--virtual-drop 0.27] [--json] [--check]

It does what ``softcatch run`` does, from another language on the official client library:
connect, set the collision thresholds, the end effector (the plate's top centre) and the
tool's load, move gently to the FR3 catching pose (joint impedance, a quintic profile), then
run ``softcatch_step`` in the 1 kHz torque loop and report the callback times and
``control_command_success_rate``. Without a sensor it feeds a zero wrench stamped now and
tells the core the plate is massless (as ``fixtures/franka-sim/dry-run.toml`` does for
``softcatch run``), so no contact is declared. ``--virtual-drop H`` releases a virtual ball H
above the plate ``--drop-after`` s into the loop: a rehearsal of the pre-catch plan, reported
as the largest distance between the plan and the plate while it tracks it. ``--check`` exits 1
unless there was no reflex, the success rate stayed >= 0.95, the plate held its start within
5 mm until a release and (with a drop) tracked the plan within 30 mm.

Run it at SCHED_FIFO where allowed (``chrt -f 50``), as a robot's control process runs: at
normal priority the simulator's own Python threads compete with it for the cores and the
rehearsal's tracking spreads (measured 19-29 mm against 14-17 mm with ``chrt``).

The Python loop costs what the Rust bridge does not: every tick builds the ABI's input from
pybind11 lists (state, zero Jacobian, mass matrix, Coriolis) and ctypes arrays; the figures it
prints (median, p99, max of readOnce-to-writeOnce) are that cost plus ``softcatch_step``.
"""

import argparse
import ctypes
import json
import math
import statistics
import sys
import time
from pathlib import Path

import pylibfranka as franka

ABI_VERSION = 3
c_double, c_uint32, c_int32, c_size_t = ctypes.c_double, ctypes.c_uint32, ctypes.c_int32, ctypes.c_size_t
#: The FR3 catching pose (softcatch_fixtures::plant::FR3_CATCH_POSE).
FR3_CATCH_POSE = [1.3487113847662768, 0.9667995453371758, -1.3856843191234565,
                  -2.200663613061704, -1.9994567593496304, 1.096224693991992, 1.8347630356622593]
#: The fixture's tool (ToolParams::default(), as `softcatch scene --json` prints it): the EE
#: (plate top centre) 38 mm above the flange, 0.47 kg with its centre of mass 29 mm out.
EE_HEIGHT = 0.038
LOAD_MASS = 0.47
LOAD_COM = [0.0, 0.0, 0.029148936170212768]
LOAD_INERTIA = [0.0012249804078014188, 0, 0, 0, 0.0012249804078014188, 0, 0, 0,
                0.002363708333333333]
BALL_RADIUS = 0.0475


class Config(ctypes.Structure):
    _fields_ = [("version", c_uint32), ("method", c_uint32), ("robot", c_uint32),
                ("has_contact_law", c_uint32), ("object_mass", c_double),
                ("object_radius", c_double), ("object_restitution", c_double),
                ("contact_stiffness", c_double), ("contact_exponent", c_double),
                ("plate_mass", c_double), ("plate_com", c_double * 3),
                ("sensor_offset", c_double * 3), ("contact_threshold", c_double),
                ("wrench_max_age", c_double), ("object_max_age", c_double),
                ("max_tick_gap", c_double), ("collision_joint_torque", c_double * 7),
                ("collision_cartesian", c_double * 6),
                ("has_expected_release", c_uint32), ("reserved", c_uint32),
                ("expected_release", c_double * 3), ("planner_dt", c_double),
                ("planner_work_budget", c_uint32), ("warm_up", c_uint32)]


class RobotState(ctypes.Structure):
    _fields_ = [("O_T_EE", c_double * 16), ("zero_jacobian", c_double * 42),
                ("mass", c_double * 49), ("coriolis", c_double * 7), ("gravity", c_double * 7),
                ("tau_J", c_double * 7), ("q", c_double * 7), ("dq", c_double * 7),
                ("time", c_double)]


class Wrench(ctypes.Structure):
    _fields_ = [("force", c_double * 3), ("torque", c_double * 3), ("time", c_double)]


class Object(ctypes.Structure):
    _fields_ = [("kind", c_uint32), ("reserved", c_uint32), ("position", c_double * 3),
                ("velocity", c_double * 3), ("time", c_double)]


class Input(ctypes.Structure):
    _fields_ = [("version", c_uint32), ("reserved", c_uint32), ("robot", RobotState),
                ("wrench", Wrench), ("object", Object)]


class Output(ctypes.Structure):
    _fields_ = [("version", c_uint32), ("phase", c_uint32), ("planner_status", c_uint32),
                ("planner_iterations", c_uint32), ("flags", c_uint32), ("reserved", c_uint32),
                ("tau_d", c_double * 7), ("desired_position", c_double * 3),
                ("desired_velocity", c_double * 3), ("stiffness", c_double * 6),
                ("contact_force", c_double * 3), ("catch_time", c_double),
                ("catch_position", c_double * 3)]


METHODS = {"fp-ic": 0, "vm-ic": 1, "vm-vic": 2}
PHASES = ["Idle", "PreCatch", "PostCatch", "Hold", "Fault"]


def load(path):
    lib = ctypes.CDLL(str(path))
    lib.softcatch_config_default.argtypes = [c_uint32, ctypes.POINTER(Config)]
    lib.softcatch_catcher_new.argtypes = [ctypes.POINTER(Config), ctypes.c_char_p, c_size_t,
                                          ctypes.POINTER(ctypes.c_void_p), ctypes.c_char_p,
                                          c_size_t]
    lib.softcatch_catcher_free.argtypes = [ctypes.c_void_p]
    lib.softcatch_step.argtypes = [ctypes.c_void_p, ctypes.POINTER(Input),
                                   ctypes.POINTER(Output)]
    lib.softcatch_fault_message.argtypes = [ctypes.c_void_p, ctypes.c_char_p, c_size_t]
    lib.softcatch_struct_size.argtypes = [c_uint32]
    lib.softcatch_struct_size.restype = c_size_t
    for kind, cls in enumerate((Config, Input, Output)):
        if lib.softcatch_struct_size(kind) != ctypes.sizeof(cls):
            sys.exit(f"pylibfranka_loop.py: {cls.__name__} is {ctypes.sizeof(cls)} bytes here, "
                     f"{lib.softcatch_struct_size(kind)} in {path}: the mirror is out of date")
    return lib


def quintic(q0, q1, duration):
    """Joint positions at time t of a rest-to-rest quintic from q0 to q1."""
    def at(t):
        s = min(max(t / duration, 0.0), 1.0)
        b = s * s * s * (10 - 15 * s + 6 * s * s)
        return [a + (c - a) * b for a, c in zip(q0, q1)]
    return at


def move_to(robot, goal, speed=0.3):
    """Joint impedance motion to `goal`, peak joint speed `speed` rad/s."""
    start = list(robot.read_once().q)
    span = max(abs(a - b) for a, b in zip(start, goal))
    duration = max(1.0, 1.875 * span / speed)
    path = quintic(start, goal, duration)
    ctrl = robot.start_joint_position_control(franka.ControllerMode.JointImpedance)
    t = 0.0
    while True:
        _, period = ctrl.readOnce()
        t += period.to_sec()
        command = franka.JointPositions(path(t))
        command.motion_finished = t >= duration
        ctrl.writeOnce(command)
        if command.motion_finished:
            return


def run(a):
    lib = load(a.lib)
    config = Config()
    if lib.softcatch_config_default(1, ctypes.byref(config)) != 0:
        sys.exit("softcatch_config_default refused the FR3")
    config.method = METHODS[a.method]
    config.plate_mass = 0.0  # a constant stand-in reading shows no plate inertia
    model_bytes = Path(a.model).read_bytes() if config.method != 0 else None
    catcher = ctypes.c_void_p()
    error = ctypes.create_string_buffer(512)
    status = lib.softcatch_catcher_new(ctypes.byref(config), model_bytes,
                                       len(model_bytes or b""), ctypes.byref(catcher), error, 512)
    if status != 0:
        sys.exit(f"softcatch_catcher_new: {status}: {error.value.decode()}")
    report = {"ticks": 0, "reflexes": [], "exception": None}
    try:
        robot = franka.Robot(a.robot, franka.RealtimeConfig.kIgnore)
        robot.automatic_error_recovery()
        robot.set_collision_behavior([20.0] * 7, list(config.collision_joint_torque),
                                     [20.0] * 6, list(config.collision_cartesian))
        ee = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, EE_HEIGHT, 1]
        robot.set_EE(ee)
        robot.set_load(LOAD_MASS, LOAD_COM, LOAD_INERTIA)
        model = robot.load_model()
        move_to(robot, FR3_CATCH_POSE)
        inp, out = Input(), Output()
        inp.version = out.version = ABI_VERSION
        callback_us, success, tracking, phases, held = [], [], [], [], []
        start = None
        drop_position = None
        t = 0.0
        ctrl = robot.start_torque_control()
        while True:
            state, period = ctrl.readOnce()
            began = time.perf_counter()
            t += period.to_sec()
            r = inp.robot
            r.O_T_EE[:] = state.O_T_EE
            r.zero_jacobian[:] = model.zero_jacobian(state)
            r.mass[:] = model.mass(state)
            r.coriolis[:] = model.coriolis(state)
            r.gravity[:] = model.gravity(state)
            r.tau_J[:] = state.tau_J
            r.q[:] = state.q
            r.dq[:] = state.dq
            r.time = t
            inp.wrench.time = t  # the stand-in sensor: zero, fresh every tick
            inp.object.kind = 0
            if a.virtual_drop and drop_position is None and t >= a.drop_after:
                plate = state.O_T_EE[12:15]
                drop_position = [plate[0], plate[1], plate[2] + a.virtual_drop + BALL_RADIUS]
                inp.object.kind = 1  # released at rest, now
                inp.object.position[:] = drop_position
                inp.object.time = t
            status = lib.softcatch_step(catcher, ctypes.byref(inp), ctypes.byref(out))
            finished = t >= a.duration
            command = franka.Torques(list(out.tau_d))
            command.motion_finished = finished
            callback_us.append((time.perf_counter() - began) * 1e6)
            ctrl.writeOnce(command)
            success.append(state.control_command_success_rate)
            phase = PHASES[out.phase] if out.phase < len(PHASES) else str(out.phase)
            if not phases or phases[-1] != phase:
                phases.append(phase)
            p = state.O_T_EE[12:15]
            start = start or p
            if phase == "Idle":
                held.append(math.dist(p, start))
            if phase == "PreCatch" and out.planner_status in (1, 2):
                tracking.append(math.dist(p, list(out.desired_position)))
            report["ticks"] += 1
            if status < 0:
                raise RuntimeError(f"softcatch_step returned {status}")
            if finished:
                break
    except franka.FrankaException as e:
        report["exception"] = str(e)
    finally:
        message = ctypes.create_string_buffer(256)
        lib.softcatch_fault_message(catcher, message, 256)
        lib.softcatch_catcher_free(catcher)
    try:
        errors = robot.read_once().last_motion_errors
        if errors:
            report["reflexes"].append(str(errors))
    except Exception as e:  # the robot is gone: say so
        report["reflexes"].append(f"state unreadable: {e}")
    ordered = sorted(callback_us) or [float("nan")]
    report.update({
        "method": a.method,
        "callback_median_us": statistics.median(ordered),
        "callback_p99_us": ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))],
        "callback_max_us": ordered[-1],
        "command_success_rate_mean": statistics.fmean(success[1:]) if len(success) > 1 else None,
        "command_success_rate_min": min(success[1:]) if len(success) > 1 else None,
        "phases": phases,
        "fault": message.value.decode() or None,
        "virtual_drop_m": a.virtual_drop,
        "hold_max_m": max(held) if held else None,
        "tracking_max_m": max(tracking) if tracking else None,
        "tracking_ticks": len(tracking),
    })
    return report


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", required=True, help="robot address (franka-sim: 127.0.0.1)")
    p.add_argument("--lib", required=True, type=Path, help="libsoftcatch.so")
    p.add_argument("--model", type=Path, default=Path(__file__).resolve().parents[3]
                   / "fixtures" / "models" / "post_catch.json", help="post-catch model file")
    p.add_argument("--method", choices=sorted(METHODS), default="vm-vic")
    p.add_argument("--duration", type=float, default=5.0, help="seconds of the torque loop")
    p.add_argument("--virtual-drop", type=float, help="rehearse a drop from this height, m")
    p.add_argument("--drop-after", type=float, default=0.5, help="loop time of the drop, s")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.add_argument("--check", action="store_true",
                   help="exit 1 unless no reflex, success rate >= 0.95, tracking <= 30 mm")
    a = p.parse_args(argv)
    report = run(a)
    if a.json:
        print(json.dumps(report))
    else:
        for k, v in report.items():
            print(f"  {k:<28} {v}")
    if a.check:
        problems = []
        if report["exception"] or report["reflexes"]:
            problems.append(f"reflex or exception: {report['exception']} {report['reflexes']}")
        if report["fault"]:
            problems.append(f"the core faulted: {report['fault']}")
        rate = report["command_success_rate_min"]
        if rate is None or report["command_success_rate_mean"] < 0.95:
            problems.append(f"success rate {report['command_success_rate_mean']} < 0.95")
        if report["hold_max_m"] is None or report["hold_max_m"] > 0.005:
            problems.append(f"the plate left its start by {report['hold_max_m']} m (5 mm)")
        if a.virtual_drop:
            if not report["tracking_ticks"]:
                problems.append("no plan was tracked")
            elif report["tracking_max_m"] > 0.03:
                problems.append(f"tracking {report['tracking_max_m'] * 1e3:.1f} mm > 30 mm")
        if problems:
            print("pylibfranka_loop.py: " + "; ".join(problems), file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
