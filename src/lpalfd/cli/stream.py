"""``lpalfd stream MODEL``: live retargeting, frame by frame (issue 28).

Frames come from standard input (JSON lines or CSV rows), a UDP port on localhost
(``--udp PORT``), or a recording replayed at its own rate (``--replay clip.bvh|.csv|...``,
read as ``lpalfd transfer`` reads demonstrations); every frame goes through
:class:`lpalfd.transfer.retarget.Retargeter` and one joint command per frame is
written to standard output (JSON lines or CSV) or sent to a UDP address
(``--udp-out HOST:PORT``). With ``--hold-rate HZ``, a live stream that goes silent gets
a command every period anyway (:meth:`~lpalfd.transfer.retarget.Retargeter.missing`).

A JSON frame is an object with ``t`` (seconds; default: the arrival time) and one of
``position`` / ``x`` (the hand in the teacher frame, 3 numbers), ``joints`` / ``q``
(teacher joints, a list or an object name -> value) or ``keypoints`` (role -> 3
numbers). A pose model (``[fit] task`` pose) follows the hand's orientation too: its
``position`` frames also carry ``orientation``, the hand's orientation in the teacher
frame as a pose demonstration's (a unit quaternion ``[qx, qy, qz, qw]``, scalar last,
or a 3 x 3 rotation matrix as a list of its rows, whose columns are the hand frame's
axes), and its
``joints`` are the 7 of the teacher with its wrist; keypoints are refused. A CSV row is
``t,x,y,z`` (a pose model: ``t,x,y,z,qx,qy,qz,qw``) or ``t,<teacher joints>`` (a header
line naming the columns is optional; a pose model's 7-value rows need one, or
``--input``). A command line is ``{"t", "positions": {joint: rad, ...} (every
robot joint, the controller's order), "status", "latency_ms", "error_mm", "reliable",
"limited"}`` (a pose model's also ``"error_deg"``, the estimated orientation error);
``status`` is the retargeter's (``ok``, ``gap``, ``late``, ``repeated``,
``extrapolated``, ``held``) or ``malformed`` (the frame could not be read: one warning
line on stderr, and the command of a missing frame). Ctrl-C ends the stream cleanly:
the lines written are complete and a summary goes to stderr.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import socket
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from lpalfd.exceptions import ConfigError, DataError

#: Largest line (bytes) of a frame read from stdin or UDP.
MAX_LINE = 65536


def register(subparsers: Any) -> None:
    """Add ``stream``."""
    from lpalfd.cli._types import add_setting_flags
    from lpalfd.cli.teach import _add_people_options

    p = subparsers.add_parser(
        "stream",
        help="retarget live: frames in (stdin, UDP or a replayed recording), joint commands out",
        description="Follow a person live: each frame (a hand position in the teacher frame, "
        "teacher joints, or skeleton keypoints) is mapped to a robot joint command at once, "
        "using only the frames before it (causal filter, LPA, refinement on the learned "
        "model, velocity and acceleration limits, an error estimate). One command per "
        "frame on standard output (JSON lines or CSV) or to a UDP address. Ctrl-C stops. "
        'A JSON frame: {"t": s, "position": [x, y, z]} (teacher frame, m), '
        '{"t": s, "joints": [...]} or {"t": s, "keypoints": {role: [x, y, z]}}; '
        "a pose model (fitted with the tool's orientation) also needs the hand's "
        'orientation with the position: "orientation": [qx, qy, qz, qw] (unit quaternion, '
        "scalar last, teacher frame, as a pose demonstration's) or a 3x3 rotation matrix "
        "(rows); its CSV rows are t,x,y,z,qx,qy,qz,qw, and its commands carry error_deg.",
    )
    p.add_argument("model", help="model.npz written by 'lpalfd fit'")
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--replay", metavar="FILE",
        help="replay a recording at its own rate (BVH, C3D, skeleton CSV, t,x,y,z, "
        "t,x,y,z,qx,qy,qz,qw (a pose model) or teacher-joint CSV) instead of reading "
        "standard input",
    )  # fmt: skip
    src.add_argument(
        "--udp", type=int, metavar="PORT", help="read frames from this UDP port on localhost"
    )
    p.add_argument(
        "--input", choices=("position", "joints", "keypoints"),
        help="what a frame is (default: from the first frame's fields or column count)",
    )  # fmt: skip
    p.add_argument("--format", choices=("json", "csv"), default="json", help="output format")
    p.add_argument(
        "--udp-out", metavar="HOST:PORT", help="send each command line to this UDP address"
    )
    p.add_argument(
        "--speed", type=float, default=1.0, help="replay speed factor (default 1: real time)"
    )
    p.add_argument(
        "--no-drop", dest="drop", action="store_false",
        help="replay every frame even when late (default: a frame whose successor is "
        "already due is dropped, and counted)",
    )  # fmt: skip
    p.add_argument("--no-filter", action="store_true", help="no causal low-pass on the frames")
    add_setting_flags(p, "refine")
    p.add_argument(
        "--start", default="first",
        help="the robot's posture when the stream starts: 'first' (already at the first "
        "frame's posture, default), 'home' (the model's robot home) or joint values a,b,c,...",
    )  # fmt: skip
    p.add_argument(
        "--hold-rate", type=float, metavar="HZ",
        help="stdin / UDP: when no frame comes for 1.5 periods of HZ, write a command every "
        "period anyway (the motion extrapolated for 0.1 s, then braked to a stop and held; "
        "status extrapolated / held). Default: one command per frame only",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    _add_people_options(p)
    p.set_defaults(func=_cmd_stream)


# ------------------------------------------------------------------------ frames
def _start(text: str, model: Any) -> Any:
    if text == "first":
        return None
    if text == "home":
        return model.robot_home
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != model.n_joints or not all(math.isfinite(v) for v in vals):
        raise ConfigError(
            f"--start must be 'first', 'home' or {model.n_joints} joint values "
            f"({','.join(model.joints)}), got {text!r}"
        )
    return np.array(vals)


class _Parser:
    """Frames of stdin / UDP lines: JSON objects or CSV rows (see the module docstring)."""

    def __init__(self, kind: str | None, teacher_joints: list[str], pose: bool = False) -> None:
        self.kind = kind
        self.teacher_joints = teacher_joints
        self.pose = pose  # a pose model: position frames carry the hand's orientation
        self.header: list[str] | None = None
        self.seen_rows = False  # a header comes before the first row, or never

    def _set_kind(self, kind: str) -> None:
        if self.kind is None:
            self.kind = kind
        elif self.kind != kind:
            raise DataError(f"a {kind} frame in a stream of {self.kind} frames")

    def parse(self, line: str) -> tuple[Any, float | None] | None:
        """``(frame, t or None)``; None for a blank line or a header; DataError if bad."""
        text = line.strip()
        if not text or text.startswith("#"):
            return None
        if text.startswith("{"):
            return self._json(text)
        cells = [c.strip() for c in next(csv.reader([text]))]
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            if self.header is None and not self.seen_rows:
                self.header = [c.lower() for c in cells]
                return None
            raise DataError("a CSV row with a value that is not a number") from None
        self.seen_rows = True
        names = self.header or []
        if names and len(names) != len(vals):
            raise DataError(f"{len(vals)} values for the {len(names)} columns {names}")
        t = vals[0] if (not names or names[0] in ("t", "time")) else None
        body = vals[1:] if t is not None else vals
        n_t = len(self.teacher_joints)
        n_pos = 7 if self.pose else 3  # a pose: x, y, z, qx, qy, qz, qw
        kind = self.kind
        if kind is None and self.pose and names:
            kind = "position" if "qw" in names else "joints"
        if kind is None:
            if self.pose and n_pos == n_t and len(body) == n_t:
                raise DataError(
                    f"{len(body)} values: the hand's pose (x, y, z, qx, qy, qz, qw) or the "
                    f"{n_t} teacher joints? name the columns in a header line or give --input"
                )
            kind = "position" if len(body) == n_pos else "joints"
        if kind == "keypoints":
            raise DataError("keypoint frames are JSON lines ({'keypoints': {...}})")
        want = n_pos if kind == "position" else n_t
        if len(body) != want:
            raise DataError(
                f"expected t and {want} values ({kind}), got {len(vals)} values in the row"
            )
        self._set_kind(kind)
        return np.array(body), t

    def _json(self, text: str) -> tuple[Any, float | None]:
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataError(f"not valid JSON ({exc.msg} at column {exc.colno})") from None
        if not isinstance(obj, dict):
            raise DataError("a JSON frame must be an object")
        t = obj.get("t")
        if t is not None and (isinstance(t, bool) or not isinstance(t, int | float)):
            raise DataError(f"'t' must be a number of seconds, got {t!r}")
        for key, kind in (("position", "position"), ("x", "position"), ("joints", "joints"),
                          ("q", "joints"), ("keypoints", "keypoints")):  # fmt: skip
            if key in obj:
                value = obj[key]
                if kind == "joints" and isinstance(value, dict):
                    missing = [j for j in self.teacher_joints if j not in value]
                    if missing:
                        raise DataError(f"joints {missing} missing from the frame")
                    value = [value[j] for j in self.teacher_joints]
                if kind != "keypoints" and not isinstance(value, list):
                    raise DataError(f"{key!r} must be a list of numbers")
                if kind == "keypoints" and not isinstance(value, dict):
                    raise DataError("'keypoints' must be an object role -> [x, y, z]")
                if kind == "position" and self.pose and len(value) != 7:
                    if "orientation" not in obj:
                        raise DataError(
                            "a pose model's frame needs the hand's 'orientation' with its "
                            "position: [qx, qy, qz, qw] (scalar last) or a 3x3 rotation matrix"
                        )
                    rot = obj["orientation"]
                    if not isinstance(rot, list):
                        raise DataError("'orientation' must be [qx, qy, qz, qw] or 3 rows of 3")
                    value = {"position": value, "orientation": rot}
                self._set_kind(kind)
                return value, None if t is None else float(t)
        raise DataError("a JSON frame needs 'position', 'joints' or 'keypoints'")


def _lines_stdin(timeout: float | None = None) -> Iterator[str | None]:
    """Lines of standard input; with ``timeout`` (s), None whenever no line came for that
    long (read from the file descriptor, so that no line waits in a buffer meanwhile)."""
    if timeout is None:
        for line in sys.stdin:
            yield "\x00too long" if len(line) > MAX_LINE else line
        return
    import os
    import select

    fd = sys.stdin.fileno()
    buf = b""
    while True:
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            yield None
            continue
        chunk = os.read(fd, MAX_LINE)
        if not chunk:  # end of input
            if buf:
                yield buf.decode("utf-8", errors="replace")
            return
        buf += chunk
        *done, buf = buf.split(b"\n")
        for line in done:
            yield line.decode("utf-8", errors="replace")
        if len(buf) > MAX_LINE:
            buf = b""
            yield "\x00too long"


def _lines_udp(port: int, timeout: float | None = None) -> Iterator[str | None]:
    if not 0 < port < 65536:
        raise ConfigError(f"--udp must be a port number in 1-65535, got {port}")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as exc:
        sock.close()
        raise ConfigError(
            f"--udp {port}: cannot listen on 127.0.0.1:{port} ({exc.strerror})"
        ) from None
    sock.settimeout(timeout or 0.5)  # so that Ctrl-C is seen while nothing arrives
    try:
        while True:
            try:
                data = sock.recv(MAX_LINE)
            except TimeoutError:
                if timeout is not None:
                    yield None
                continue
            yield from data.decode("utf-8", errors="replace").splitlines()
    finally:
        sock.close()


# ------------------------------------------------------------------------ output
class _Writer:
    def __init__(self, model: Any, fmt: str, udp_out: str | None) -> None:
        self.fmt = fmt
        self.pose = getattr(model, "task", "position") == "pose"
        self.names = list(model.order) if model.order else [*model.joints, *model.fixed]
        self.fixed = dict(model.fixed)
        self.moving = {j: i for i, j in enumerate(model.joints)}
        self.sock = None
        self.addr: tuple[str, int] | None = None
        if udp_out:
            host, _, port = udp_out.rpartition(":")
            try:
                self.addr = (host or "127.0.0.1", int(port))
            except ValueError:
                raise ConfigError(f"--udp-out must be HOST:PORT, got {udp_out!r}") from None
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if fmt == "csv":
            head = ["t", *self.names, "status", "latency_ms", "error_mm",
                    *(["error_deg"] if self.pose else []), "reliable", "limited"]  # fmt: skip
            self._emit(",".join(head))

    def _emit(self, line: str) -> None:
        if self.sock is not None and self.addr is not None:
            self.sock.sendto(line.encode(), self.addr)
        else:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()

    def write(self, cmd: Any, status: str, latency_s: float) -> None:
        values = [
            float(cmd.q[self.moving[j]]) if j in self.moving else float(self.fixed[j])
            for j in self.names
        ]
        err = cmd.estimated_error_m * 1000 if math.isfinite(cmd.estimated_error_m) else None
        rad = cmd.estimated_error_rad
        deg = math.degrees(rad) if math.isfinite(rad) else None
        if self.fmt == "csv":
            cells = [f"{cmd.t:.6f}", *(f"{v:.9g}" for v in values), status,
                     f"{latency_s * 1000:.3f}", "" if err is None else f"{err:.4f}",
                     *([("" if deg is None else f"{deg:.4f}")] if self.pose else []),
                     str(bool(cmd.reliable)).lower(), str(bool(cmd.limited)).lower()]  # fmt: skip
            self._emit(",".join(cells))
            return
        doc = {
            "t": round(float(cmd.t), 6),
            "positions": {j: round(v, 9) for j, v in zip(self.names, values, strict=True)},
            "status": status,
            "latency_ms": round(latency_s * 1000, 3),
            "error_mm": None if err is None else round(err, 4),
            **({"error_deg": None if deg is None else round(deg, 4)} if self.pose else {}),
            "reliable": bool(cmd.reliable),
            "limited": bool(cmd.limited),
        }
        self._emit(json.dumps(doc, separators=(",", ":")))


# ------------------------------------------------------------------------ command
def _cmd_stream(args: argparse.Namespace) -> int:
    from lpalfd.cli._signals import Terminated
    from lpalfd.transfer.model import TransferModel
    from lpalfd.transfer.retarget import Retargeter

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise ConfigError(f"--speed must be > 0, got {args.speed!r}")
    model = TransferModel.load(args.model)
    teacher_joints = list(model.teacher.load().joint_names)
    pose = model.task == "pose"
    start = _start(args.start, model)
    people = _people_options(model, args)
    writer = _Writer(model, args.format, args.udp_out)
    stats = _Stats()

    def make(kind: str) -> Retargeter:
        return Retargeter(
            model, input=kind, arm=people.get("arm", "left"),
            filter=None if args.no_filter else "auto", refine=args.refine, start=start,
        )  # fmt: skip

    try:
        if args.replay:
            _replay(args, model, teacher_joints, people, make, writer, stats)
        else:
            hold = None
            if args.hold_rate is not None:
                if not (math.isfinite(args.hold_rate) and args.hold_rate > 0):
                    raise ConfigError(f"--hold-rate must be > 0 Hz, got {args.hold_rate!r}")
                hold = 1.0 / args.hold_rate
            timeout = hold
            lines = _lines_udp(args.udp, timeout) if args.udp is not None else _lines_stdin(timeout)
            _live(lines, _Parser(args.input, teacher_joints, pose), make, writer, stats, hold)
    except Terminated:
        raise
    except KeyboardInterrupt:
        if not args.quiet:
            print(f"lpalfd stream: stopped (Ctrl-C); {stats.summary()}", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"lpalfd stream: {stats.summary()}", file=sys.stderr)
    return 0


def _people_options(model: Any, args: argparse.Namespace) -> dict[str, Any]:
    from lpalfd.cli.teach import _people

    return _people(model.summary.get("demonstration_options") or {}, args)


class _Stats:
    def __init__(self) -> None:
        self.latency: list[float] = []
        self.dropped = 0
        self.malformed = 0
        self.statuses: dict[str, int] = {}

    def add(self, status: str, latency_s: float) -> None:
        self.latency.append(latency_s)
        self.statuses[status] = self.statuses.get(status, 0) + 1

    def summary(self) -> str:
        n = len(self.latency)
        if not n:
            return "no frames"
        lat = np.asarray(self.latency) * 1000
        counts = ", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items()))
        return (
            f"{n} commands ({counts}), {self.dropped} frames dropped; latency median "
            f"{np.median(lat):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms"
        )


def _live(
    lines: Iterator[str | None], parser: _Parser, make: Any, writer: _Writer, stats: _Stats,
    hold: float | None = None,
) -> None:  # fmt: skip
    """Frames from stdin / UDP: one command per frame line, as soon as it is read; with
    ``hold`` (s), one command per ``hold`` while no frame comes (``Retargeter.missing``,
    on the frames' clock: the last frame's time plus the wall time since it came)."""
    # built before the first frame (the learned model, its spacing): not in its latency;
    # rebuilt (cheaply) if the first frame is of another kind
    r = make(parser.kind or "position")
    started = False
    t_open = time.monotonic()
    n = 0
    last_wall = 0.0
    for line in lines:
        arrived = time.perf_counter()
        if line is None:  # no frame for a while (only with hold)
            if r.last_cmd is None or r.last_frame_t is None or hold is None:
                continue
            # after 1.5 periods without a frame, a command every period, on the frames'
            # clock (the last frame's time plus the wall time since it came)
            since = time.monotonic() - last_wall
            t_now = r.last_frame_t + since
            if since >= 1.5 * hold and t_now > r.last_cmd.t:
                cmd = r.missing(t_now)
                latency = time.perf_counter() - arrived
                writer.write(cmd, cmd.status, latency)
                stats.add(cmd.status, latency)
            continue
        n += 1
        try:
            if line.startswith("\x00"):
                raise DataError(f"longer than {MAX_LINE} bytes")
            got = parser.parse(line)
            if got is None:
                continue
            frame, t = got
            if t is None:
                t = time.monotonic() - t_open
            if not started:
                assert parser.kind is not None
                if parser.kind != r.input:
                    r = make(parser.kind)
                started = True
            cmd = r.step(frame, t)
            status = cmd.status
            if status not in ("late", "repeated"):
                last_wall = time.monotonic()
        except DataError as exc:
            stats.malformed += 1
            print(f"lpalfd stream: warning: line {n}: {exc}", file=sys.stderr)
            if r.last_cmd is None:
                continue  # nothing to hold yet
            # a malformed frame is a missing one: one frame period after the last command
            # (on the frames' clock)
            cmd = r.missing(r.last_cmd.t + (r.period or 1.0 / 120.0))
            status = "malformed"
        latency = time.perf_counter() - arrived
        writer.write(cmd, status, latency)
        stats.add(status, latency)


def _replay(
    args: argparse.Namespace, model: Any, teacher_joints: list[str], people: dict[str, Any],
    make: Any, writer: _Writer, stats: _Stats,
) -> None:  # fmt: skip
    """A recording at its own rate (``--speed``): frame i is due ``t_i / speed`` after the
    start; a frame whose successor is already due is dropped (unless ``--no-drop``);
    latency is from the frame's due time to its command written."""
    from lpalfd.teach import workflow as tw

    # without the zero-phase low-pass of people's motion (--lowpass, or the model's): it
    # looks ahead over the whole clip; the stream's causal filter runs instead
    people = {k: v for k, v in people.items() if k != "lowpass_hz"}
    (demo,) = tw.read_demos([args.replay], teacher_joints, people=people)
    from lpalfd.cli.teach import _user_warnings

    pose = model.task == "pose"
    with _user_warnings("stream"):
        tw.warn_position_only([demo], model.task)
    frames = demo.points if demo.points is not None else demo.joints
    assert frames is not None
    if pose and demo.points is not None:
        if demo.orientations is None:
            raise DataError(
                f"{args.replay}: a pose model follows the hand's orientation too; this "
                "recording has none (a pose replay is t,x,y,z,qx,qy,qz,qw or teacher joints)"
            )
        from scipy.spatial.transform import Rotation

        frames = np.hstack([demo.points, Rotation.from_matrix(demo.orientations).as_quat()])
    r = make("position" if demo.points is not None else "joints")
    t = np.asarray(demo.t, float)
    due = (t - t[0]) / args.speed
    clock = time.perf_counter
    t_start = clock()
    for i in range(t.size):
        now = clock() - t_start
        if now < due[i]:
            time.sleep(due[i] - now)
        elif args.drop and i + 1 < t.size and clock() - t_start >= due[i + 1]:
            stats.dropped += 1
            continue
        cmd = r.step(frames[i], t[i])
        latency = clock() - t_start - due[i]
        writer.write(cmd, cmd.status, latency)
        stats.add(cmd.status, latency)


# kept importable for the benchmark (bench/bench_stream.py reads the lines back)
def read_commands(text: str) -> list[dict[str, Any]]:
    """The JSON command lines of ``lpalfd stream`` (for tests and benchmarks)."""
    return [json.loads(line) for line in io.StringIO(text) if line.strip()]
