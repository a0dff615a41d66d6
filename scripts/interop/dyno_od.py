"""Drive `rig emulate dyno --pty` with plain pyserial, as lab code does: read
the DSP6001's `OD` answer by position (speed in characters 2-6, torque in
8-12, direction in 13). Exits non-zero on any failure. Usage: dyno_od.py PTY"""

import sys
import time

import serial

port = serial.Serial(sys.argv[1], 19200, timeout=2)


def ask(command):
    port.write(command.encode("ascii") + b"\r\n")


def od():
    ask("OD")
    line = port.readline().decode("ascii")
    assert line.endswith("\r\n"), repr(line)
    body = line[:-2]
    assert len(body) == 13, f"{body!r} is not 13 characters"
    assert body[0] == "S" and body[6] == "T", repr(body)
    speed = int(body[1:6])
    torque = float(body[7:12])
    direction = body[12]
    assert direction in "RLA", repr(body)
    assert "." in body[7:12], repr(body)
    return body, speed, torque, direction


def settled(set_point, limit_s=5.0):
    """OD polled until the speed is within 1 % of a set point, as lab code
    waits for a speed step; the last reading either way."""
    deadline = time.monotonic() + limit_s
    while True:
        reading = od()
        if abs(reading[1] - set_point) <= 0.01 * set_point or time.monotonic() > deadline:
            return reading
        time.sleep(0.1)


ask("UR6")  # N.mm
time.sleep(0.2)
body, free_speed, torque, direction = od()
print(f"      -: {body!r}  speed {free_speed} rpm, torque {torque} N.mm, {direction}")
assert free_speed > 1000 and direction == "R", "the motor runs free at start"
for set_point in [3000, 12000]:
    ask(f"N{set_point}")
    body, speed, torque, direction = settled(set_point)
    print(f"{'N' + str(set_point):>7}: {body!r}  speed {speed} rpm, torque {torque} N.mm, {direction}")
    assert abs(speed - set_point) <= 0.01 * set_point, f"speed {speed} never reached N{set_point}"
    assert direction != "A", "alarm"
# Held at 3000 rpm the brake loads the motor more than at 12000 (the
# motor's falling torque-speed curve): read by position, that must show.
ask("N3000")
slow = settled(3000)
ask("N12000")
fast = settled(12000)
print(f"torque at 3000 rpm {slow[2]} N.mm > at 12000 rpm {fast[2]} N.mm")
assert slow[2] > fast[2], "torque does not fall with speed"
ask("Q0.3")
time.sleep(1.5)
body, speed, torque, direction = od()
print(f"   Q0.3: {body!r}  speed {speed} rpm, torque {torque} N.mm, {direction}")
assert abs(torque - 0.3) < 0.02, f"torque {torque} N.mm is not the 0.3 set"
ask("R")
print("pyserial OD interop: ok")
