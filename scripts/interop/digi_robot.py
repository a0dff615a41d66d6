"""Drive `rig emulate robot --pty` with Digi's own XBee library (digi-xbee),
as a lab's script would: open the radio, read its device information, send
WHO_AM_I and SET_PID_GAINS to the robot's 16-bit address and take the
replies, start telemetry and read back every sample. Exits non-zero on any
failure. Usage: digi_robot.py PTY API_MODE

NOT YET PASSING (issue 15): opening the radio and reading its device
information works in API modes 1 and 2, and WHO_AM_I is answered; then
digi-xbee 1.5.0, on every RX16 packet from a node whose 64-bit address the
packet does not carry, asks that node for SH and SL synchronously from its
one reader thread (reader.py, PacketListener.run -> __try_add_remote_device
-> XBeeNetwork._add_remote), so it cannot read the answer and stalls for its
sync timeout; a TX status meanwhile is missed. Not run by .ci/run yet."""

import struct
import sys
import time

from digi.xbee.devices import Raw802Device
from digi.xbee.models.address import XBee16BitAddress
from digi.xbee.exception import TimeoutException
from digi.xbee.models.mode import OperatingMode

port, api_mode = sys.argv[1], int(sys.argv[2])
ROBOT = XBee16BitAddress.from_hex_string("2052")
SAMPLES = 150

dev = Raw802Device(port, 57600)
dev.open()
try:
    expected = {1: OperatingMode.API_MODE, 2: OperatingMode.ESCAPED_API_MODE}[api_mode]
    print(f"operating mode: {dev.operating_mode}")
    assert dev.operating_mode == expected, f"expected {expected}"
    print(f"hardware version: {dev.get_hardware_version()}")
    print(f"firmware version: {dev.get_firmware_version().hex().upper()}")
    print(f"64-bit address: {dev.get_64bit_addr()}")
    print(f"16-bit address: {dev.get_16bit_addr()}")
    print(f"node id: {dev.get_node_id()!r}")
    print(f"protocol: {dev.get_protocol()}")

    # The lab's robots use 16-bit addresses: Raw802Device's own call for
    # them sends TX requests 0x01 (and waits for the radio's TX status).
    def send(payload):
        dev.send_data_16(ROBOT, payload)

    def payloads(timeout):
        """RF data from the robot until `timeout` s pass with nothing."""
        while True:
            try:
                message = dev.read_data(timeout)
            except TimeoutException:
                return
            if message is None:
                return
            if message.remote_device.get_16bit_addr() == ROBOT:
                yield bytes(message.data)

    def reply(kind, timeout=3.0):
        """The first payload of imageproc type `kind` to arrive."""
        for data in payloads(timeout):
            if len(data) >= 2 and data[1] == kind:
                return data
        raise SystemExit(f"no reply of type 0x{kind:02X} within {timeout} s")

    send(bytes([0, 0x8E]))
    who = reply(0x8E)[2:].decode("ascii", "replace")
    print(f"WHO_AM_I: {who!r}")
    assert "TAYLRoACH" in who, who
    # A packet from a node it does not know makes digi-xbee ask that node's
    # radio for its serial number (remote AT SH, SL) in the background,
    # holding its one synchronous sender meanwhile; a TX status that comes
    # in then is missed. Let it finish, as a lab script that waits would.
    time.sleep(1.0)
    node = dev.get_network().get_device_by_16(ROBOT)
    print(f"robot's radio, as the library learnt it: {node}")

    gains = struct.pack("<10h", 100, 5, 1, 0, 0, 100, 5, 1, 0, 0)
    send(bytes([0, 0x82]) + gains)
    echo = reply(0x82)
    assert echo[2:] == gains, echo
    print("SET_PID_GAINS: echoed")

    send(bytes([0, 0x89]) + struct.pack("<I", SAMPLES))
    time.sleep(SAMPLES / 150 + 0.3)
    indices = set()
    # Like any lab script: ask again for what did not come (at most 3 times).
    for _ in range(3):
        send(bytes([0, 0x8B]) + struct.pack("<I", SAMPLES))
        for data in payloads(1.0):
            if len(data) >= 6 and data[1] == 0x89:
                indices.add(struct.unpack_from("<I", data, 2)[0])
        if len(indices) == SAMPLES:
            break
    missing = sorted(set(range(SAMPLES)) - indices)
    print(f"read back {len(indices)} of {SAMPLES} samples")
    assert not missing, f"missing samples {missing[:20]}"
finally:
    dev.close()
print(f"digi-xbee interop, API mode {api_mode}: ok")
