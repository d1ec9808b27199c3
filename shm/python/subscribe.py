#!/usr/bin/env python3
"""Subscribe to a softcatch shared-memory channel and print what arrives.

    python3 shm/python/subscribe.py wrench                  # one line per sample, readable
    python3 shm/python/subscribe.py controller_log --json   # one JSON object per sample
    python3 shm/python/subscribe.py wrench --count 100 --timeout 5

For users' own tools: copy the pattern, keep `softcatch_msgs.py` beside it. Needs the iceoryx2
Python package of the same release as the Rust side (`pip install -r
shm/python/requirements.txt` into a virtual environment).

The script only *opens* channels: the Rust publisher creates each service with its settings
(history, buffer, one publisher, safe overflow; `shm/src/ipc.rs`), so a subscriber can never
create a service with other settings first. Until the channel exists the script waits (up to
`--timeout`), so it can be started before or after the publisher. It polls every millisecond;
samples that arrive faster are buffered by iceoryx2 (the channel's subscriber buffer) and
counted as lost from the sequence numbers if the buffer overflowed.

Exit status: 0 after `--count` samples (or on Ctrl-C), 1 when nothing arrived within
`--timeout` seconds, 2 on bad arguments.
"""

import argparse
import ctypes
import json
import sys
import time

import iceoryx2 as iox2

import softcatch_msgs as msgs

CHANNELS = {
    "wrench": msgs.WrenchSample,
    "object": msgs.ObjectObservation,
    "release": msgs.ReleaseTrigger,
    "controller_log": msgs.ControllerLog,
    "host_status": msgs.HostStatus,
}


def as_plain(value):
    """A ctypes value as plain Python data (nested structures as dicts, arrays as lists)."""
    if isinstance(value, ctypes.Structure):
        return {name: as_plain(getattr(value, name)) for name, _ in value._fields_}
    if isinstance(value, ctypes.Array):
        return [as_plain(v) for v in value]
    return value


def typed(cls):
    """The message class with the `type_name()` iceoryx2 uses to match the Rust type."""
    return type(cls.__name__, (cls,), {"type_name": classmethod(lambda c: cls.TYPE_NAME)})


def open_channel(node, name, cls, deadline):
    """Opens `name` once its publisher has created it; None if it never appears."""
    service_name = iox2.ServiceName.new(name)
    while True:
        try:
            return node.service_builder(service_name).publish_subscribe(typed(cls)).open()
        except iox2.PublishSubscribeOpenError:
            if time.monotonic() > deadline:
                return None
            time.sleep(0.01)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("channel", choices=sorted(CHANNELS))
    parser.add_argument("--prefix", default="softcatch", help="service name prefix")
    parser.add_argument("--count", type=int, default=0, help="stop after N samples (0: never)")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="give up after this many seconds without a sample")
    parser.add_argument("--json", action="store_true", help="one JSON object per sample")
    args = parser.parse_args(argv)

    cls = CHANNELS[args.channel]
    name = f"{args.prefix}/{args.channel}"
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    service = open_channel(node, name, cls, time.monotonic() + args.timeout)
    if service is None:
        print(f"subscribe.py: no channel {name} within {args.timeout} s", file=sys.stderr)
        return 1
    subscriber = service.subscriber_builder().create()
    print(f"subscribed to {name} ({cls.TYPE_NAME})", file=sys.stderr, flush=True)

    received, lost, last_sequence = 0, 0, None
    last_arrival = time.monotonic()
    tick = iox2.Duration.from_millis(1)
    try:
        while args.count == 0 or received < args.count:
            node.wait(tick)
            sample = subscriber.receive()
            if sample is None:
                if time.monotonic() - last_arrival > args.timeout:
                    print(f"subscribe.py: {name} silent for {args.timeout} s", file=sys.stderr)
                    return 1
                continue
            message = cls.from_buffer_copy(bytes(sample.payload().contents))
            del sample
            last_arrival = time.monotonic()
            received += 1
            sequence = message.header.sequence
            if last_sequence is not None and sequence > last_sequence + 1:
                lost += sequence - last_sequence - 1
            last_sequence = sequence
            if args.json:
                print(json.dumps(as_plain(message)), flush=True)
            else:
                print(f"#{sequence} t={message.header.stamp_ns} ns "
                      + " ".join(f"{k}={v}" for k, v in as_plain(message).items() if k != "header"),
                      flush=True)
    except (KeyboardInterrupt, iox2.NodeWaitFailure):
        pass
    print(f"subscribe.py: {received} samples, {lost} lost", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
