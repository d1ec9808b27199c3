#!/usr/bin/env python3
"""ctypes mirror of the softcatch-shm message types (shm/src), standard library only.

Each class has the same fields, in the same order, as its Rust `#[repr(C)]` struct, the
versioned `TYPE_NAME` that identifies its channel type, and the named enum and flag values of
its `u32` fields. Bytes received from a softcatch channel are read with e.g.
`WrenchSample.from_buffer_copy(payload)`.

Keep this file in step with the Rust types: `cargo test -p softcatch-shm` runs

    python3 shm/python/softcatch_msgs.py check -

with the layout description the Rust side prints (`cargo run -p softcatch-shm --example
layout`) on standard input, and fails on any difference in a size, alignment, offset, element
kind, type name or named value.
"""

import ctypes
import sys

u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f64 = ctypes.c_double


class Header(ctypes.Structure):
    """The first field of every message: CLOCK_MONOTONIC stamp (ns) and sequence number."""

    _fields_ = [("stamp_ns", u64), ("sequence", u64)]


class WrenchSample(ctypes.Structure):
    """Wrist force/torque sample, sensor frame: force N, torque Nm about the sensor origin."""

    TYPE_NAME = "softcatch/WrenchSample/v1"
    STATUS_TARED = 1 << 0
    STATUS_SATURATED = 1 << 1
    STATUS_DEVICE_FAULT = 1 << 2
    STATUS_GAP_BEFORE = 1 << 3
    _fields_ = [
        ("header", Header),
        ("force", f64 * 3),
        ("torque", f64 * 3),
        ("status", u32),
        ("device_status", u32),
    ]


class ObjectObservation(ctypes.Structure):
    """Object state in the base frame O: m, quaternion [x, y, z, w], m/s, rad/s."""

    TYPE_NAME = "softcatch/ObjectObservation/v1"
    SOURCE_UNKNOWN = 0
    SOURCE_MOTION_CAPTURE = 1
    SOURCE_CAMERA = 2
    SOURCE_SIMULATION = 3
    SOURCE_PREDICTION = 4
    VALID_POSITION = 1 << 0
    VALID_ORIENTATION = 1 << 1
    VALID_VELOCITY = 1 << 2
    VALID_ANGULAR_VELOCITY = 1 << 3
    _fields_ = [
        ("header", Header),
        ("position", f64 * 3),
        ("orientation", f64 * 4),
        ("velocity", f64 * 3),
        ("angular_velocity", f64 * 3),
        ("source", u32),
        ("valid", u32),
    ]


class ReleaseTrigger(ctypes.Structure):
    """The object was released at `release_ns` (CLOCK_MONOTONIC), optionally from `position`."""

    TYPE_NAME = "softcatch/ReleaseTrigger/v1"
    SOURCE_UNKNOWN = 0
    SOURCE_OPERATOR = 1
    SOURCE_DROPPER = 2
    SOURCE_SIMULATION = 3
    SOURCE_TRACKER = 4
    VALID_POSITION = 1 << 0
    _fields_ = [
        ("header", Header),
        ("release_ns", u64),
        ("position", f64 * 3),
        ("source", u32),
        ("valid", u32),
    ]


class ControllerLog(ctypes.Structure):
    """The controller's per-tick record (base frame O, SI units; see shm/src/log.rs)."""

    TYPE_NAME = "softcatch/ControllerLog/v1"
    PHASE_IDLE = 0
    PHASE_PRE_CATCH = 1
    PHASE_POST_CATCH = 2
    PHASE_HOLD = 3
    PHASE_FAULT = 4
    PLANNER_IDLE = 0
    PLANNER_PLANNED = 1
    PLANNER_DEGRADED = 2
    PLANNER_OBJECT_GONE = 3
    PLANNER_INVALID_INPUT = 4
    FLAG_CONTACT = 1 << 0
    FLAG_CATCHING_POINT = 1 << 1
    FLAG_TORQUE_SATURATED = 1 << 2
    FLAG_RATE_SATURATED = 1 << 3
    FLAG_STALE_INPUT = 1 << 4
    _fields_ = [
        ("header", Header),
        ("time", f64),
        ("phase", u32),
        ("planner_status", u32),
        ("planner_iterations", u32),
        ("flags", u32),
        ("ee_position", f64 * 3),
        ("ee_velocity", f64 * 3),
        ("desired_position", f64 * 3),
        ("desired_velocity", f64 * 3),
        ("stiffness", f64 * 6),
        ("force", f64 * 3),
        ("torque", f64 * 3),
        ("tau", f64 * 7),
        ("object_position", f64 * 3),
        ("object_velocity", f64 * 3),
        ("catch_time", f64),
        ("catch_position", f64 * 3),
        ("step_ns", u32),
        ("reserved", u32),
    ]


class HostStatus(ctypes.Structure):
    """Health counters of the host process, cumulative since it started."""

    TYPE_NAME = "softcatch/HostStatus/v1"
    STATE_STARTING = 0
    STATE_RUNNING = 1
    STATE_STOPPING = 2
    STATE_FAULT = 3
    FAULT_ROBOT = 1 << 0
    FAULT_SENSOR_STALE = 1 << 1
    FAULT_OBJECT_STALE = 1 << 2
    FAULT_LOG_OVERFLOW = 1 << 3
    _fields_ = [
        ("header", Header),
        ("state", u32),
        ("faults", u32),
        ("ticks", u64),
        ("deadline_misses", u64),
        ("lost_messages", u64),
        ("worst_step_ns", u64),
        ("pid", u32),
        ("reserved", u32),
    ]


MESSAGES = [WrenchSample, ObjectObservation, ReleaseTrigger, ControllerLog, HostStatus]

_SCALARS = {u32: "u32", u64: "u64", f64: "f64"}


def _kind(ty):
    """The Rust side's element kind of a ctypes field type: u32, f64[3], Header, ..."""
    if ty is Header:
        return "Header"
    if issubclass(ty, ctypes.Array):
        return f"{_SCALARS[ty._type_]}[{ty._length_}]"
    return _SCALARS[ty]


def describe_struct(cls, type_name):
    """The description lines of one structure, in the Rust side's format."""
    name = cls.__name__
    lines = [f"type {name} {type_name} {ctypes.sizeof(cls)} {ctypes.alignment(cls)}"]
    for field, ty in cls._fields_:
        desc = getattr(cls, field)
        lines.append(f"field {name} {field} {desc.offset} {desc.size} {_kind(ty)}")
    for key, value in vars(cls).items():
        if key.isupper() and key != "TYPE_NAME" and isinstance(value, int):
            lines.append(f"const {name} {key} {value}")
    return lines


def describe():
    """The description lines of the header and every message."""
    lines = describe_struct(Header, "-")
    for cls in MESSAGES:
        lines += describe_struct(cls, cls.TYPE_NAME)
    return lines


def check(rust_lines):
    """Compares the Rust description with this mirror's; returns the differences."""
    rust = sorted(line.strip() for line in rust_lines if line.strip())
    mine = sorted(describe())
    only_rust = [line for line in rust if line not in mine]
    only_python = [line for line in mine if line not in rust]
    if len(rust) != len(set(rust)):
        only_rust.append("(duplicate lines in the Rust description)")
    return [f"rust only:   {line}" for line in only_rust] + [
        f"python only: {line}" for line in only_python
    ]


def main(argv):
    if len(argv) == 2 and argv[1] == "describe":
        print("\n".join(describe()))
        return 0
    if len(argv) == 3 and argv[1] == "check":
        if argv[2] == "-":
            rust_lines = sys.stdin.read().splitlines()
        else:
            with open(argv[2], encoding="utf-8") as f:
                rust_lines = f.read().splitlines()
        differences = check(rust_lines)
        for line in differences:
            print(line)
        if differences:
            print(f"softcatch_msgs.py disagrees with the Rust layout ({len(differences)} lines)")
            return 1
        print(f"softcatch_msgs.py agrees with the Rust layout ({len(describe())} lines)")
        return 0
    print("usage: softcatch_msgs.py describe | check FILE|-", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
