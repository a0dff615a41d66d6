"""Drive `rig emulate robot --pty` with Digi's own XBee library (digi-xbee),
as a lab's script would: open the radio, read its device information, send
WHO_AM_I and SET_PID_GAINS to the robot's 16-bit address and take the
replies, start telemetry and read back every sample. Exits non-zero on any
failure. Usage: digi_robot.py PTY API_MODE [HOST_NODE_ID ROBOT_NODE_ID]
(the node identifiers the twin was given; by default rig's defaults)

One thing the script must do that a lab's script must do too, on real radios:
digi-xbee 1.5.0, on every RX16 packet (a sender using its 16-bit address,
as the robot does), asks the sender's radio for its serial number (remote AT
SH, SL) synchronously from its one reader thread, which is the thread that
would read the answer (reader.py PacketListener.run -> XBeeNetwork._add_remote;
upstream digidotcom/xbee-python #296). Each packet then stalls the reader for
twice the 4 s sync timeout. The script learns the robot's radio once from the
main thread (remote AT, answered as 0x97) and lets the network find a known
16-bit address in its cache instead of asking again."""

import struct
import sys
import time

from digi.xbee.devices import Raw802Device, RemoteRaw802Device, XBeeNetwork
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from digi.xbee.exception import TimeoutException
from digi.xbee.models.mode import OperatingMode

port, api_mode = sys.argv[1], int(sys.argv[2])
host_node_id, robot_node_id = (sys.argv[3:5] + ["RIG HOST", "TAYLROACH"][len(sys.argv[3:5]):])
ROBOT = XBee16BitAddress.from_hex_string("2052")
SAMPLES = 150

_add_remote = XBeeNetwork._add_remote


def _add_remote_known_by_16(network, remote, reason):
    """The library's own _add_remote, after filling in the 64-bit address of
    a sender already in the cache under its 16-bit address (see above)."""
    if remote is not None and remote.is_remote():
        x16 = remote.get_16bit_addr()
        if x16 is not None and not XBee64BitAddress.is_known_node_addr(remote.get_64bit_addr()):
            known = network.get_device_by_16(x16)
            if known is not None and XBee64BitAddress.is_known_node_addr(known.get_64bit_addr()):
                remote._64bit_addr = known.get_64bit_addr()
    return _add_remote(network, remote, reason)


XBeeNetwork._add_remote = _add_remote_known_by_16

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
    assert dev.get_node_id() == host_node_id, f"expected node id {host_node_id!r}"
    print(f"protocol: {dev.get_protocol()}")

    # The robot's radio, read over the air by remote AT from this thread.
    robot = RemoteRaw802Device(dev, x16bit_addr=ROBOT)
    # init=False: with init the library first forgets the 16-bit address it
    # was given, then has no address to send to.
    robot.read_device_info(init=False)
    print(f"robot's radio by remote AT: 64-bit {robot.get_64bit_addr()}, "
          f"16-bit {robot.get_16bit_addr()}, node id {robot.get_node_id()!r}, "
          f"hardware {robot.get_hardware_version()}, "
          f"firmware {robot.get_firmware_version().hex().upper()}")
    assert robot.get_node_id() == robot_node_id, f"expected robot node id {robot_node_id!r}"
    dev.get_network().add_remote(robot)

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
