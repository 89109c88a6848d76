#!/usr/bin/env python3
"""Follows the progress of a running railopt study from outside railopt.

It joins the study's iceoryx2 domain with the official Python bindings
(the `iceoryx2` package, the same 0.10.0 as railopt), subscribes to
`railopt/status` and prints a line when the stage or the state changes,
and otherwise at most every --every seconds while jobs get done:

    12/499 jobs, training, phase 1, running

It ends when the study does: 0 when it finished, 1 when it failed or its
planner vanished, 2 when no study appeared within --timeout seconds.

    python3 examples/watch-study/watch_study.py study-out          # the output folder
    python3 examples/watch-study/watch_study.py study-out/config/iceoryx2.toml

The payload is read through a ctypes mirror of the `#[repr(C)]` type
`StudyStatus` of `messages/src/wire.rs`. iceoryx2 checks only its type
name, size and alignment; the field offsets are part of railopt's wire
contract, and `cargo test -p railopt-messages --test layout` compares this
mirror (`--layout`) with the Rust type.
"""

import argparse
import ctypes
import os
import sys
import time

STATUS_SERVICE = "railopt/status"
# The config file the planner writes into the study's output folder.
DOMAIN_CONFIG_FILE = os.path.join("config", "iceoryx2.toml")
MESSAGE_CAPACITY = 1024


class WireText(ctypes.Structure):
    """iceoryx2's `StaticString<1024>`: bytes, a terminator, the length."""

    _fields_ = [
        ("data", ctypes.c_uint8 * MESSAGE_CAPACITY),
        ("terminator", ctypes.c_uint8),
        ("len", ctypes.c_uint64),
    ]

    def text(self) -> str:
        length = min(self.len, MESSAGE_CAPACITY)
        return bytes(self.data[:length]).decode("utf-8", errors="replace")


class StudyStatus(ctypes.Structure):
    """Mirror of `railopt_messages::StudyStatus`."""

    _fields_ = [
        ("done", ctypes.c_uint64),
        ("total", ctypes.c_uint64),
        ("replayed", ctypes.c_uint64),
        ("requeued", ctypes.c_uint64),
        ("duplicates", ctypes.c_uint64),
        ("not_leased", ctypes.c_uint64),
        ("incomplete", ctypes.c_uint64),
        ("phase", ctypes.c_uint32),
        ("state", ctypes.c_uint32),
        ("stage", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("message", WireText),
    ]

    @staticmethod
    def type_name() -> str:
        # Must equal the Rust `#[type_name]`, or the service does not open.
        return "railopt/StudyStatus/v5"


# `railopt_messages::study_stage::NAMES`, indexed by code.
STAGES = [
    "jobs",
    "training",
    "hold-out",
    "truth check",
    "validation",
    "fit and decision",
    "candidate validation",
    "monte carlo",
    "report",
]

# `railopt_messages::study_state`.
RUNNING, FINISHED, FAILED = 1, 2, 3
STATES = {RUNNING: "running", FINISHED: "finished", FAILED: "failed"}


def print_layout() -> None:
    """The mirror's layout, one fact a line, for the contract test."""
    print("type_name", StudyStatus.type_name())
    print("size", ctypes.sizeof(StudyStatus))
    print("align", ctypes.alignment(StudyStatus))
    for name, kind in StudyStatus._fields_:
        print("field", name, getattr(StudyStatus, name).offset, ctypes.sizeof(kind))
    for code, name in enumerate(STAGES):
        print("stage", code, name)


def describe(status: StudyStatus) -> str:
    stage = STAGES[status.stage] if status.stage < len(STAGES) else f"stage {status.stage}"
    state = STATES.get(status.state, f"state {status.state}")
    line = f"{status.done}/{status.total} jobs, {stage}, phase {status.phase}, {state}"
    if status.state == FAILED:
        line += f": {status.message.text()}"
    return line


def config_path(where: str) -> str:
    return os.path.join(where, DOMAIN_CONFIG_FILE) if os.path.isdir(where) else where


def watch(where: str, timeout_s: float, every_s: float) -> int:
    try:
        import iceoryx2 as iox2
    except ImportError:
        print("watch_study: the iceoryx2 Python bindings are not installed "
              "(pip install iceoryx2==0.10.0)", file=sys.stderr)
        return 2

    deadline = time.monotonic() + timeout_s
    path = config_path(where)
    # The planner writes the file as it starts: wait for it.
    while not os.path.isfile(path):
        if time.monotonic() > deadline:
            print(f"watch_study: no study config at {path}", file=sys.stderr)
            return 2
        time.sleep(0.1)

    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.from_file(iox2.FilePath.new(path))
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("watch_study.py"))
        .config(config)
        .create(iox2.ServiceType.Ipc)
    )
    name = iox2.ServiceName.new(STATUS_SERVICE)
    # Open only, never create: the planner creates the service with the
    # study's limits, and a service created here would have others.
    while True:
        try:
            service = node.service_builder(name).publish_subscribe(StudyStatus).open()
            events = node.service_builder(name).event().open()
            break
        except (iox2.PublishSubscribeOpenError, iox2.EventOpenError) as error:
            if time.monotonic() > deadline:
                print(f"watch_study: {STATUS_SERVICE} did not appear ({error})", file=sys.stderr)
                return 2
            time.sleep(0.1)
    subscriber = service.subscriber_builder().create()
    listener = events.listener_builder().create()

    printed = None  # (done, total, stage, phase, state) of the last line
    printed_at = 0.0
    seen_planner = False
    while True:
        sample = subscriber.receive()
        while sample is not None:
            status = sample.payload().contents
            key = (status.done, status.total, status.stage, status.phase, status.state)
            line = describe(status)
            del sample
            changed = printed is None or key[2:] != printed[2:]
            due = key != printed and time.monotonic() - printed_at >= every_s
            if changed or due:
                print(line, flush=True)
                printed, printed_at = key, time.monotonic()
            if key[4] != RUNNING:
                return 0 if key[4] == FINISHED else 1
            sample = subscriber.receive()
        publishers = service.dynamic_config.number_of_publishers
        seen_planner = seen_planner or publishers > 0
        if seen_planner and publishers == 0:
            print("watch_study: the planner is gone before the study ended", file=sys.stderr)
            return 1
        # Sleeps until the planner announces a status (it does every
        # 200 ms and at each change of stage); the timeout only bounds the
        # check for a vanished planner.
        listener.timed_wait(iox2.Duration.from_millis(500))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("where", nargs="?", default="study-out",
                        help="the study's output folder or its config/iceoryx2.toml")
    parser.add_argument("--timeout", type=float, default=60.0,
                        help="seconds to wait for the study to appear")
    parser.add_argument("--every", type=float, default=1.0,
                        help="seconds between lines while the stage stays the same")
    parser.add_argument("--layout", action="store_true",
                        help="print the StudyStatus mirror's layout and exit")
    args = parser.parse_args()
    if args.layout:
        print_layout()
        return 0
    return watch(args.where, args.timeout, args.every)


if __name__ == "__main__":
    sys.exit(main())
