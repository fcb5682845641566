"""A loopback fake of a UR e-Series controller and a Robotiq 2F-85 URCap, for ur_rtde.

    python tests/fake_ur.py --host 127.0.0.2 [--powered-off] [--protective-stop-after S] [--object-pos N]

It speaks the controller's wire protocols on the given loopback address, as ur_rtde 1.6
uses them: RTDE v2 on 30004 (version negotiation, controller version, output and input
recipes, start/pause, data packages both ways), the dashboard server on 29999, the script
port 30003 (and 30002), where ``RTDEControlInterface`` uploads its URScript, and the
Robotiq URCap socket on 63352 (ASCII ``SET``/``GET``). The uploaded script is not
interpreted: its command handshake is emulated (``input_int_register_0`` = command,
arguments in ``input_double_register_*``, ``output_int_register_0`` 1 = ready, 2 = done,
async progress on ``output_int_register_2``), with the safety fields a real controller
reports (protective stop: safety mode 3, safety status bit 2; the script stops; unlocking
is refused for 5 s). Honest about the protocols and the handshake; not about dynamics
(joints follow commands at a velocity limit) nor the real safety system.

``--protective-stop-after S``: a protective stop S seconds into the first servo stream, as
a collision would cause. ``--object-pos N``: closing fingers stop on an object at Robotiq
position N (0 open .. 255 closed); none by default. Runs until SIGTERM. Run it as its own
process: the ur_rtde constructors block holding the GIL.
"""

from __future__ import annotations

import argparse
import re
import socket
import struct
import sys
import threading
import time

TICK = 0.004          # s: controller and script loop (the real one runs at 500 Hz)
MAX_SEND_HZ = 125.0   # data packages per second at most, whatever the recipe asks (CPU on a 2-core box)
JOINT_SPEED = 3.0     # rad/s: how fast the fake joints follow a servo target
VERBOSE = False
HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]

VEC6 = ("target_q target_qd target_qdd target_current target_moment actual_q actual_qd actual_current "
        "joint_control_output actual_TCP_pose actual_TCP_speed actual_TCP_force target_TCP_pose target_TCP_speed "
        "joint_temperatures actual_joint_voltage ft_raw_wrench payload_inertia actual_current_window "
        "external_force_torque actual_current_as_torque target_joint_torques joint_position_deviation_ratio").split()
TYPES = {**{n: "VECTOR6D" for n in VEC6},
         **{n: "DOUBLE" for n in ("timestamp actual_execution_time speed_scaling target_speed_fraction actual_momentum "
                                  "actual_main_voltage actual_robot_voltage actual_robot_current standard_analog_input0 "
                                  "standard_analog_input1 standard_analog_output0 standard_analog_output1 io_current "
                                  "tool_analog_input0 tool_analog_input1 tool_output_current tool_temperature payload "
                                  "euromap67_24V_voltage euromap67_24V_current speed_slider_fraction "
                                  "standard_analog_output_0 standard_analog_output_1").split()},
         **{n: "UINT64" for n in ("actual_digital_input_bits", "actual_digital_output_bits")},
         **{n: "INT32" for n in ("robot_mode", "safety_mode", "safety_status", "tool_output_voltage")},
         **{n: "UINT32" for n in ("runtime_state robot_status_bits safety_status_bits analog_io_types "
                                  "euromap67_input_bits euromap67_output_bits tool_mode tool_analog_input_types "
                                  "output_bit_registers0_to_31 output_bit_registers32_to_63 input_bit_registers0_to_31 "
                                  "input_bit_registers32_to_63 script_control_line speed_slider_mask").split()},
         **{n: "UINT8" for n in ("tool_output_mode tool_digital_output0_mode tool_digital_output1_mode "
                                 "standard_digital_output_mask standard_digital_output configurable_digital_output_mask "
                                 "configurable_digital_output tool_digital_output_mask tool_digital_output "
                                 "standard_analog_output_mask standard_analog_output_type").split()},
         "joint_mode": "VECTOR6INT32", "actual_tool_accelerometer": "VECTOR3D", "payload_cog": "VECTOR3D",
         "elbow_position": "VECTOR3D", "elbow_velocity": "VECTOR3D"}
FORMAT = {"DOUBLE": "d", "UINT8": "B", "BOOL": "?", "UINT32": "I", "UINT64": "Q", "INT32": "i", "VECTOR3D": "3d",
          "VECTOR6D": "6d", "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I"}


def log(msg: str) -> None:
    if VERBOSE:
        print(msg, file=sys.stderr, flush=True)


def rtde_type(name: str) -> str:
    if name in TYPES:
        return TYPES[name]
    m = re.fullmatch(r"(input|output)_(int|double|bit)_register_(\d+)", name)
    if m:
        return {"int": "INT32", "double": "DOUBLE", "bit": "BOOL"}[m.group(2)]
    return "NOT_FOUND"


class Controller:
    """The robot's state, the emulated control script and a simple joint follower."""

    def __init__(self, powered_off: bool, protective_stop_after: float | None):
        self.lock = threading.RLock()
        self.q, self.target = list(HOME), list(HOME)
        self.move_speed = JOINT_SPEED
        self.robot_mode = 3 if powered_off else 7      # 3 POWER_OFF, 5 IDLE, 7 RUNNING
        self.safety_mode, self.safety_bits = 1, 1      # NORMAL; bit 0 normal mode
        self.stop_time = None
        self.script = False                            # the control script is running
        self.executing = self.pending = False
        self.inputs: dict[str, object] = {}
        self.outputs: dict[str, object] = {}
        self.async_move = False
        self.protective_stop_after, self.servo_started = protective_stop_after, None
        self.t0 = time.monotonic()

    # -- values for output recipes ---------------------------------------------------------
    def value(self, name: str):
        kind = rtde_type(name)
        if name == "timestamp":
            return time.monotonic() - self.t0
        if name in ("actual_q", "target_q"):
            return tuple(self.q)
        if name == "robot_mode":
            return self.robot_mode
        if name == "safety_mode" or name == "safety_status":
            return self.safety_mode
        if name == "safety_status_bits":
            return self.safety_bits
        if name == "runtime_state":
            return 2 if self.script else 1             # PLAYING / STOPPED
        if name == "robot_status_bits":
            return (1 if self.robot_mode >= 5 else 0) | (2 if self.script else 0)
        if name == "speed_scaling" or name == "target_speed_fraction":
            return 1.0
        if name in self.outputs:
            return self.outputs[name]
        if name.startswith("input_") and name in self.inputs:
            return self.inputs[name]
        return {"VECTOR6D": (0.0,) * 6, "VECTOR3D": (0.0,) * 3, "VECTOR6INT32": (0,) * 6,
                "VECTOR6UINT32": (0,) * 6, "DOUBLE": 0.0, "BOOL": False}.get(kind, 0)

    def reg_d(self, i: int) -> float:
        return float(self.inputs.get(f"input_double_register_{i}", 0.0))

    def reg_i(self, i: int) -> int:
        return int(self.inputs.get(f"input_int_register_{i}", 0))

    def out(self, name: str, v) -> None:
        self.outputs[name] = v

    # -- safety ---------------------------------------------------------------------------
    def protective_stop(self) -> None:
        self.safety_mode, self.safety_bits, self.stop_time = 3, 4, time.monotonic()
        self.target, self.script, self.pending = list(self.q), False, False
        self.out("output_int_register_0", 0)

    def unlock(self) -> str:
        if self.safety_mode != 3:
            return "Protective stop releasing"
        if time.monotonic() - self.stop_time < 5.0:
            return ("Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective "
                    "stop before unlocking")
        self.safety_mode, self.safety_bits = 1, 1
        return "Protective stop releasing"

    def start_script(self) -> None:
        if self.robot_mode == 7 and self.safety_mode == 1:
            self.script, self.executing, self.servo_started = True, False, None
            self.out("output_int_register_0", 1)
            self.out("output_int_register_2", -1)

    # -- the loop -------------------------------------------------------------------------
    def tick(self) -> None:
        with self.lock:
            self._follow()
            if self.servo_started is not None and self.protective_stop_after is not None and \
                    time.monotonic() - self.servo_started > self.protective_stop_after:
                self.protective_stop_after = None  # once
                self.protective_stop()
            if not self.script:
                return
            cmd = self.reg_i(0)
            if cmd in (11, 9, 10, 6, 24, 25, 26, 27, 38):      # real-time commands: process, stay ready
                self._process(cmd)
                self.out("output_int_register_0", 1)
            elif cmd == 0:
                self.executing = False
                self.out("output_int_register_0", 1)
            elif not self.executing:
                self.executing = True
                self.out("output_int_register_0", 0)
                if self._process(cmd):
                    self.out("output_int_register_0", 2)
            elif self.pending and self.q == self.target:   # a blocking moveJ arrived
                self.pending = False
                self.out("output_int_register_0", 2)

    def _follow(self) -> None:
        step = self.move_speed * TICK
        self.q = [q + max(-step, min(step, t - q)) for q, t in zip(self.q, self.target)]
        if self.async_move and self.q == self.target:
            self.async_move = False
            self.out("output_int_register_2", -1)

    def _process(self, cmd: int) -> bool:
        """Run one command; False when it does not finish with 'done' (stop script)."""
        if cmd == 1:                                     # moveJ(q, v, a, async)
            self.target = [self.reg_d(i) for i in range(6)]
            self.move_speed = max(0.05, min(JOINT_SPEED, self.reg_d(6)))
            if self.reg_i(1) == 1:
                self.async_move = True
                self.out("output_int_register_2", 0)
            else:
                self.pending = True       # 'done' once the joints are there
                return False
        elif cmd == 11:                                  # servoJ(q, v, a, t, lookahead, gain)
            if self.servo_started is None:
                self.servo_started = time.monotonic()
            self.move_speed, self.target = JOINT_SPEED, [self.reg_d(i) for i in range(6)]
        elif cmd in (15, 16, 33, 34):                    # speedStop, servoStop, stopL, stopJ
            self.target, self.async_move = list(self.q), False
            self.out("output_int_register_2", -1)
        elif cmd == 31:                                  # triggerProtectiveStop
            self.protective_stop()
            return False
        elif cmd == 255:                                 # stop script
            self.script = False
            self.out("output_int_register_0", 0)
            return False
        return True


# -- servers ---------------------------------------------------------------------------------
def serve(host: str, port: int, handler) -> None:
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind((host, port))
    srv.listen(8)

    def accept():
        while True:
            conn, _ = srv.accept()
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            threading.Thread(target=handler, args=(conn,), daemon=True).start()
    threading.Thread(target=accept, daemon=True).start()


def recv_exact(conn, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = conn.recv(n - len(buf))
        if not chunk:
            raise ConnectionError
        buf += chunk
    return buf


def rtde_handler(ctrl: Controller):
    def handle(conn):
        outputs: dict[int, list[str]] = {}
        inputs: dict[int, tuple[list[str], str]] = {}
        send_lock, running = threading.Lock(), threading.Event()
        period = [1.0 / MAX_SEND_HZ]

        def send(ptype: str, payload: bytes) -> None:
            with send_lock:
                conn.sendall(struct.pack(">HB", 3 + len(payload), ord(ptype)) + payload)

        def stream():
            while running.is_set():
                with ctrl.lock:
                    packs = []
                    for rid, names in outputs.items():
                        fields = b"".join(struct.pack(">" + FORMAT[rtde_type(n)], *(
                            v if isinstance(v := ctrl.value(n), tuple) else (v,))) for n in names)
                        packs.append(struct.pack(">B", rid) + fields)
                try:
                    for p in packs:
                        send("U", p)
                except OSError:
                    return
                time.sleep(period[0])

        try:
            while True:
                size, ptype = struct.unpack(">HB", recv_exact(conn, 3))
                body = recv_exact(conn, size - 3)
                t = chr(ptype)
                log(f"rtde {t} ({size} bytes)")
                if t == "V":
                    send("V", struct.pack(">B", 1))
                elif t == "v":
                    send("v", struct.pack(">IIII", 5, 15, 0, 0))
                elif t == "O":
                    freq = struct.unpack(">d", body[:8])[0]
                    names = [n for n in body[8:].decode().split(",") if n]
                    rid = len(outputs) + 1
                    outputs[rid] = names
                    period[0] = 1.0 / min(MAX_SEND_HZ, freq if freq > 0 else MAX_SEND_HZ)
                    send("O", struct.pack(">B", rid) + ",".join(rtde_type(n) for n in names).encode())
                    log(f"output recipe {rid} at {freq} Hz: {len(names)} names, unknown: "
                        f"{[n for n in names if rtde_type(n) == 'NOT_FOUND']}")
                elif t == "I":
                    names = [n for n in body.decode().split(",") if n]
                    rid = len(inputs) + 1
                    fmt = ">" + "".join(FORMAT.get(rtde_type(n), "") for n in names)
                    inputs[rid] = (names, fmt)
                    send("I", struct.pack(">B", rid) + ",".join(rtde_type(n) for n in names).encode())
                    log(f"input recipe {rid}: {names}")
                elif t == "S":  # the reply first: a data package before it fails the client's start
                    send("S", struct.pack(">B", 1))
                    running.set()
                    threading.Thread(target=stream, daemon=True).start()
                elif t == "P":
                    running.clear()
                    send("P", struct.pack(">B", 1))
                elif t == "U":
                    names, fmt = inputs[body[0]]
                    values = list(struct.unpack(fmt, body[1:]))
                    with ctrl.lock:
                        for n in names:
                            k = {"VECTOR6D": 6, "VECTOR3D": 3, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}.get(rtde_type(n), 1)
                            v, values = values[:k], values[k:]
                            ctrl.inputs[n] = tuple(v) if k > 1 else v[0]
        except (ConnectionError, OSError, struct.error, KeyError):
            running.clear()
            conn.close()
    return handle


def script_handler(ctrl: Controller):
    """Programs arrive as text, one after another on a connection the client may keep open;
    each complete ``def rtde_control(): ... end`` starts the (emulated) control script."""
    def handle(conn):
        data = b""
        try:
            while chunk := conn.recv(65536):
                data += chunk
                while (end := data.find(b"\nend\n")) >= 0 and b"NODE_CONTROL_LOOP_ENDS" in data[:end]:
                    program, data = data[:end + 5], data[end + 5:]
                    log(f"script {len(program)} bytes")
                    if program.lstrip().startswith(b"def rtde_control():"):
                        with ctrl.lock:
                            ctrl.start_script()
                if len(data) > 1 << 20:
                    data = b""
        except OSError:
            pass
        conn.close()
    return handle


def dashboard_handler(ctrl: Controller):
    def reply(cmd: str) -> str:
        with ctrl.lock:
            if cmd == "PolyscopeVersion":
                return "URSoftware 5.15.0.0 (Jan 01 2025)"
            if cmd == "version":
                return "5.15.0.0"
            if cmd == "get serial number":
                return "20235000001"
            if cmd == "get robot model":
                return "UR10"
            if cmd == "is in remote control":
                return "true"
            if cmd == "robotmode":
                return "Robotmode: " + {3: "POWER_OFF", 5: "IDLE", 7: "RUNNING"}[ctrl.robot_mode]
            if cmd in ("safetystatus", "safetymode"):
                name = {1: "NORMAL", 3: "PROTECTIVE_STOP"}[ctrl.safety_mode]
                return ("Safetystatus: " if cmd == "safetystatus" else "Safetymode: ") + name
            if cmd == "programState":
                return "PLAYING rtde_control" if ctrl.script else "STOPPED <unnamed>"
            if cmd == "running":
                return f"Program running: {'true' if ctrl.script else 'false'}"
            if cmd == "power on":
                ctrl.robot_mode = max(ctrl.robot_mode, 5)
                return "Powering on"
            if cmd == "power off":
                ctrl.robot_mode, ctrl.script = 3, False
                return "Powering off"
            if cmd == "brake release":
                if ctrl.robot_mode >= 5:
                    ctrl.robot_mode = 7
                return "Brake releasing"
            if cmd == "unlock protective stop":
                return ctrl.unlock()
            if cmd == "close safety popup":
                return "closing safety popup"
            if cmd == "close popup":
                return "closing popup"
            if cmd == "stop":
                ctrl.script = False
                return "Stopped"
            return f"could not understand: '{cmd}'"

    def handle(conn):
        f = conn.makefile("rwb")
        try:
            f.write(b"Connected: Universal Robots Dashboard Server\n")
            f.flush()
            for line in f:
                cmd = line.decode().strip()
                if cmd == "quit":
                    f.write(b"Disconnected\n")
                    f.flush()
                    break
                f.write((reply(cmd) + "\n").encode())
                f.flush()
        except OSError:
            pass
        conn.close()
    return handle


class Robotiq:
    """The 2F-85 behind the URCap socket: position 0 (open) .. 255 (closed)."""

    def __init__(self, object_pos: int | None):
        self.lock = threading.Lock()
        self.reg = {"ACT": 0, "GTO": 0, "PRE": 0, "POS": 0, "SPE": 255, "FOR": 255, "OBJ": 3, "STA": 0, "FLT": 0}
        self.object_pos, self.activated_at = object_pos, None

    def tick(self) -> None:
        with self.lock:
            r = self.reg
            if r["ACT"] and r["STA"] == 1 and time.monotonic() - self.activated_at > 0.5:
                r["STA"] = 3
            if r["STA"] != 3 or not r["GTO"] or r["OBJ"] != 0:
                return
            step = max(1, int(round(r["SPE"] / 255 * 8)) + 1)   # 255 positions in ~0.4 s at full speed
            direction = 1 if r["PRE"] > r["POS"] else -1
            nxt = r["POS"] + direction * min(step, abs(r["PRE"] - r["POS"]))
            if direction > 0 and self.object_pos is not None and nxt >= self.object_pos:
                r["POS"], r["OBJ"] = self.object_pos, 2      # stopped on an object while closing
            else:
                r["POS"] = nxt
                if nxt == r["PRE"]:
                    r["OBJ"] = 3                              # at the requested position, no object

    def command(self, line: str) -> str:
        parts = line.split()
        with self.lock:
            if parts and parts[0] == "GET" and len(parts) == 2 and parts[1] in self.reg:
                return f"{parts[1]} {self.reg[parts[1]]}"
            if parts and parts[0] == "SET" and len(parts) >= 3 and len(parts) % 2 == 1:
                for k, v in zip(parts[1::2], parts[2::2]):
                    if k not in ("ACT", "GTO", "POS", "SPE", "FOR"):
                        return "?"
                    v = max(0, min(255, int(v)))
                    if k == "ACT":
                        self.reg["ACT"], self.reg["STA"] = v, 1 if v else 0
                        self.activated_at = time.monotonic()
                    elif k == "POS":
                        self.reg["PRE"] = v
                        self.reg["OBJ"] = 0 if self.reg["GTO"] and v != self.reg["POS"] else self.reg["OBJ"]
                    else:
                        self.reg[k] = v
                    if k == "GTO" and v:
                        self.reg["OBJ"] = 0 if self.reg["PRE"] != self.reg["POS"] else 3
                return "ack"
        return "?"

    def handler(self, conn):
        f = conn.makefile("rwb")
        try:
            for line in f:
                f.write((self.command(line.decode().strip()) + "\n").encode())
                f.flush()
        except OSError:
            pass
        conn.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--powered-off", action="store_true")
    ap.add_argument("--protective-stop-after", type=float, default=None)
    ap.add_argument("--object-pos", type=int, default=None)
    ap.add_argument("--verbose", action="store_true", help="log the RTDE setup requests")
    args = ap.parse_args()
    global VERBOSE
    VERBOSE = args.verbose
    if not args.host.startswith("127."):
        sys.exit("the fake controller binds loopback addresses only (127.x.y.z)")
    ctrl, gripper = Controller(args.powered_off, args.protective_stop_after), Robotiq(args.object_pos)
    serve(args.host, 30004, rtde_handler(ctrl))
    serve(args.host, 29999, dashboard_handler(ctrl))
    serve(args.host, 30003, script_handler(ctrl))
    serve(args.host, 30002, script_handler(ctrl))
    serve(args.host, 63352, gripper.handler)
    print(f"fake UR controller on {args.host}", flush=True)
    while True:
        ctrl.tick()
        gripper.tick()
        time.sleep(TICK)


if __name__ == "__main__":
    raise SystemExit(main())
