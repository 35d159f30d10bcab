"""A LAN-XI Open API streaming client written from the protocol's description (docs/frontend.md).

It imports nothing of the server: ``requests`` for the REST calls, a socket and
``struct`` for the stream, so the tests check the server against the protocol, not
against its own encoder.
"""

from __future__ import annotations

import json
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np
import requests

HEADER = struct.Struct("<2sHHHI4BQI")
TIMEOUT_S = 60.0


@dataclass
class Message:
    message_type: int
    family: tuple[int, int, int, int]
    time_count: int
    content: bytes

    @property
    def tick_s(self) -> float:
        k, l, m, n = self.family
        return 1.0 / (2**k * 3**l * 5**m * 7**n)


@dataclass
class Decoded:
    """What a stream carried: per signal id, its interpretation and its raw values with their message times."""

    interpretations: dict[int, dict[int, object]] = field(default_factory=dict)
    raw: dict[int, list[np.ndarray]] = field(default_factory=dict)
    times: dict[int, list[tuple[int, int, tuple]]] = field(default_factory=dict)  # (time_count, n values, family)
    order_ok: bool = True  # every signal's interpretation came before its data

    def values(self, signal_id: int) -> np.ndarray:
        return np.concatenate(self.raw.get(signal_id, [np.empty(0, dtype=np.int64)]))

    def physical(self, signal_id: int) -> np.ndarray:
        it = self.interpretations[signal_id]
        return self.values(signal_id) * it[2] / 2**23 + it[3]


def recv_exactly(sock: socket.socket, n: int) -> bytes:
    data = bytearray()
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise EOFError(f"the stream ended with {len(data)} of {n} bytes")
        data += chunk
    return bytes(data)


def read_message(sock: socket.socket) -> Message:
    magic, header_length, message_type, _, _, k, l, m, n, time_count, length = HEADER.unpack(recv_exactly(sock, 28))
    assert magic == b"BK" and header_length == 28, (magic, header_length)
    return Message(message_type, (k, l, m, n), time_count, recv_exactly(sock, length))


def parse_interpretation(content: bytes) -> list[tuple[int, int, object]]:
    """(signal id, descriptor type, value) entries; the value decoded by its type (1-7 only)."""
    out, pos = [], 0
    while pos < len(content):
        signal_id, descriptor, _, length = struct.unpack_from("<HHHH", content, pos)
        pos += 8
        raw = content[pos:pos + length]
        if descriptor in (1, 6, 7):
            value: object = struct.unpack("<I", raw)[0]
        elif descriptor in (2, 3):
            value = struct.unpack("<d", raw)[0]
        elif descriptor == 4:
            value = (tuple(raw[:4]), struct.unpack("<Q", raw[4:12])[0])
        elif descriptor == 5:
            count = struct.unpack_from("<H", raw)[0]
            value = raw[2:2 + count].decode("utf-8")
            assert length == 2 + count + count % 2, "a unit is padded to an even byte count"
        else:
            raise AssertionError(f"descriptor type {descriptor} is not one a client knows")
        out.append((signal_id, descriptor, value))
        pos += length
    return out


def parse_signal_data(content: bytes) -> list[tuple[int, np.ndarray]]:
    """(signal id, int24 values) per signal of a signal-data message."""
    count, _ = struct.unpack_from("<hH", content, 0)
    pos, out = 4, []
    for _ in range(count):
        signal_id, n = struct.unpack_from("<hh", content, pos)
        pos += 4
        b = np.frombuffer(content, dtype=np.uint8, count=3 * n, offset=pos).reshape(-1, 3).astype(np.int64)
        values = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        values = np.where(values >= 1 << 23, values - (1 << 24), values)
        out.append((signal_id, values))
        pos += 3 * n
    assert pos == len(content), "a signal-data message holds exactly its signals"
    return out


def read_stream(sock: socket.socket, until, decoded: Decoded | None = None) -> Decoded:
    """Read messages into ``decoded`` until ``until(decoded)`` is true."""
    decoded = decoded or Decoded()
    while not until(decoded):
        msg = read_message(sock)
        if msg.message_type == 8:
            for signal_id, descriptor, value in parse_interpretation(msg.content):
                decoded.interpretations.setdefault(signal_id, {})[descriptor] = value
        elif msg.message_type == 1:
            for signal_id, values in parse_signal_data(msg.content):
                if signal_id not in decoded.interpretations:
                    decoded.order_ok = False
                decoded.raw.setdefault(signal_id, []).append(values)
                decoded.times.setdefault(signal_id, []).append((msg.time_count, values.size, msg.family))
    return decoded


class Rest:
    """The REST calls, each checked for the status it should get."""

    def __init__(self, url: str) -> None:
        self.url = url

    def call(self, method: str, path: str, status: int = 200, **kwargs) -> requests.Response:
        response = requests.request(method, self.url + path, timeout=TIMEOUT_S, **kwargs)
        assert response.status_code == status, (method, path, response.status_code, response.text)
        if status >= 400:
            body = response.json()
            assert isinstance(body["error"]["message"], str) and body["error"]["message"], body
        return response

    def prepare(self, *, transducers: bool = True) -> tuple[dict, list, dict]:
        """Open -> info -> detect -> transducers -> create -> default -> setup; (info, transducers, setup)."""
        self.call("PUT", "/rest/rec/open")
        info = self.call("GET", "/rest/rec/module/info").json()
        self.call("POST", "/rest/rec/channels/input/all/transducers/detect")
        while self.call("GET", "/rest/rec/onchange").json()["transducerDetectionActive"]:
            pass
        teds = self.call("GET", "/rest/rec/channels/input/all/transducers").json()
        self.call("PUT", "/rest/rec/create")
        setup = self.call("GET", "/rest/rec/channels/input/default").json()
        for channel, record in zip(setup["channels"], teds, strict=True):
            channel["destinations"] = ["socket"]
            channel["enabled"] = record is not None
            channel["transducer"] = record if transducers else None
            channel["ccld"] = bool(record and record["requiresCcld"])
        self.call("PUT", "/rest/rec/channels/input", json=setup)
        return info, teds, setup

    def port(self) -> int:
        return self.call("GET", "/rest/rec/destination/socket").json()["tcpPort"]

    def end(self) -> None:
        self.call("PUT", "/rest/rec/measurements/stop")
        self.call("PUT", "/rest/rec/finish")
        self.call("PUT", "/rest/rec/close")


# --- a client as the vendor's tested C# examples run the sequence ----------------------------------

#: The PTP body the vendor's C# InputStreaming sends first, as it sends it: with one closing brace too many.
VENDOR_SYNC_BODY = '{"synchronization": {\r\n"mode": "ptp",\r\n"domain": 11,"preferredMaster": true } } }'
#: Keys the vendor's setups carry for a module with bridge inputs; a module whose channels have none accepts them.
VENDOR_EXTRA_KEYS = {"floating": False, "polvolt": False, "ConnectorSelect": "Bridge", "bridgeCompletion": "None",
                     "bridgeQuarterCompletionImpedance": "350 Ohm", "bridgeExcCurrent": 0.0, "bridgeExcOn": True,
                     "bridgeExcVoltage": 4.0, "bridgeRemoteSenseWiring": "None", "bridgeShunt": False,
                     "bridgeSingleEnd": False, "bridgeSupplyType": "DC Voltage"}
#: The transducer record the vendor's setup gives each channel: 1 V per V, with the keys it carries.
VENDOR_TRANSDUCER = {"requires200V": False, "requiresCcld": False, "sensitivity": 1, "serialNumber": 0,
                     "type": {"model": "", "number": "None", "prefix": "", "variant": ""}, "unit": "V"}
#: How many times a state is polled before the client gives up (the C# examples poll for 255 s).
STATE_POLLS = 2000


class StateClient(Rest):
    """REST calls followed, as the C# examples do, by polling ``GET /rest/rec/onchange`` for a state."""

    def wait_for(self, state: str, key: str = "moduleState") -> dict:
        """Poll until ``key`` is ``state``; a bounded loop (:data:`STATE_POLLS` polls, a short wait between)."""
        seen = None
        for _ in range(STATE_POLLS):
            answer = self.call("GET", "/rest/rec/onchange").json()
            seen = answer[key]
            if seen == state:
                return answer
            time.sleep(0.01)
        raise AssertionError(f"waited for {key} {state}, got {seen}")

    def put(self, path: str, body: object | None = None, state: str | None = None) -> requests.Response:
        data = body if body is None or isinstance(body, str) else json.dumps(body)
        response = self.call("PUT", path, data=data, headers={"Content-Type": "application/json"})
        if state is not None:
            self.wait_for(state)
        return response


def read_one_signal_per_message(sock: socket.socket, until) -> Decoded:
    """Read as the C# readers do: of a signal-data message, the first signal id and its values only.

    Checks that every message holds exactly one signal (what such a reader needs);
    interpretations are kept for the test's own checks.
    """
    decoded = Decoded()
    while not until(decoded):
        msg = read_message(sock)
        if msg.message_type == 8:
            for signal_id, descriptor, value in parse_interpretation(msg.content):
                decoded.interpretations.setdefault(signal_id, {})[descriptor] = value
        elif msg.message_type == 1:
            number_of_signals, _, signal_id, n = struct.unpack_from("<HhHH", msg.content, 0)
            assert number_of_signals == 1, f"a signal-data message holds {number_of_signals} signals"
            b = np.frombuffer(msg.content, dtype=np.uint8, count=3 * n, offset=8).reshape(-1, 3).astype(np.int64)
            values = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
            values = np.where(values >= 1 << 23, values - (1 << 24), values)
            assert 8 + 3 * n == len(msg.content)
            if signal_id not in decoded.interpretations:
                decoded.order_ok = False
            decoded.raw.setdefault(signal_id, []).append(values)
            decoded.times.setdefault(signal_id, []).append((msg.time_count, values.size, msg.family))
    return decoded
