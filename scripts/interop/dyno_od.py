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


ask("UR6")  # N.mm
for command in ["N", "N3000", "N12000", "Q0.3"]:
    ask(command)
    time.sleep(1.5)
    body, speed, torque, direction = od()
    print(f"{command:>7}: {body!r}  speed {speed} rpm, torque {torque} N.mm, {direction}")
    assert direction != "A", "alarm"
ask("R")
print("pyserial OD interop: ok")
