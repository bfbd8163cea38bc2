import logging
import subprocess
import sys
import threading

import numpy as np
import pytest

from shared import messages as m
from shared.bus import BusTimeout, MemoryBus, Stamper, ZenohBus, _key_matches, zenoh_config
from tests.conftest import ROOT, Inbox, service_env, wait_alive


def ping(bus, text, stamp=0):
    return m.Ping(header=bus.header(m.PING, stamp), payload=text)


def test_stamper_counts_per_key():
    s = Stamper("x")
    assert [s.header("a", 5).seq, s.header("a", 6).seq, s.header("b", 7).seq] == [0, 1, 0]
    assert s.header("a", 9) == m.Header(stamp_ns=9, seq=2, source="x")


def test_key_matching():
    assert _key_matches("benchtalk/**", "benchtalk/asr/utterance")
    assert _key_matches("benchtalk/*/utterance", "benchtalk/asr/utterance")
    assert not _key_matches("benchtalk/*", "benchtalk/asr/utterance")
    assert not _key_matches("benchtalk/asr/audio", "benchtalk/asr/utterance")


def test_memory_bus_delivers_fifo_even_when_handlers_publish():
    a = MemoryBus("a")
    b = a.endpoint("b")
    seen = []

    def on(msg):
        seen.append(msg.payload)
        if msg.payload == "first":
            b.publish(m.PING, ping(b, "from-handler"))

    b.subscribe(m.PING, on)
    a.publish(m.PING, ping(a, "first"))
    assert seen == ["first", "from-handler"]


def test_bad_frames_are_logged_with_their_key_and_dropped(caplog):
    a = MemoryBus("a")
    got = []
    a.subscribe(m.PING, got.append)
    with caplog.at_level(logging.WARNING):
        a.publish_raw(m.PING.key, b"\x00garbage", "benchtalk.Ping")
        a.publish_raw(
            m.PING.key,
            m.encode(m.Utterance(header=a.header(m.UTTERANCE, 0), text="x")),
            "benchtalk.Utterance",
        )
        a.publish_raw(m.PING.key, b'{"header": 3}', "")
        a.publish(m.PING, ping(a, "still here"))
    assert [g.payload for g in got] == ["still here"]
    assert a.counters.bad_frames == 3
    lines = [r.getMessage() for r in caplog.records if "bad frame" in r.getMessage()]
    assert len(lines) == 3 and all(m.PING.key in line for line in lines)


def test_a_failing_handler_does_not_stop_the_others():
    a = MemoryBus("a")
    got = []
    a.subscribe(m.PING, lambda msg: 1 / 0)
    a.subscribe(m.PING, got.append)
    a.publish(m.PING, ping(a, "x"))
    a.publish(m.PING, ping(a, "y"))
    assert len(got) == 2 and a.counters.handler_errors == 2


def test_publish_refuses_the_wrong_type_for_a_key():
    a = MemoryBus("a")
    with pytest.raises(TypeError):
        a.publish(m.PING, m.Utterance(header=a.header(m.PING, 0), text="x"))


def test_memory_request_reply_and_liveliness():
    a = MemoryBus("a")
    b = a.endpoint("b")
    b.serve(
        m.ECHO,
        lambda req: m.Ping(header=b.header(m.ECHO, req.header.stamp_ns), payload=req.payload + "!"),
    )
    assert a.request(m.ECHO, m.Ping(header=a.header(m.ECHO, 1), payload="hi")).payload == "hi!"
    with pytest.raises(BusTimeout):
        a.request(m.PARSE, m.Utterance(header=a.header(m.PARSE, 0), text="x"))
    events = []
    a.watch_alive(lambda name, alive: events.append((name, alive)))
    token = b.declare_alive("b")
    token.close()
    assert events == [("b", True), ("b", False)]


@pytest.mark.integration
def test_publish_in_one_process_query_in_another(router, bus, tmp_path):
    peer = subprocess.Popen(
        [sys.executable, "-m", "tests.bench.bus_peer", "--connect", router.endpoint],
        cwd=ROOT,
        env=service_env(router.endpoint),
    )
    try:
        wait_alive(bus, {"peer"})
        for i in range(50):
            bus.publish(m.PING, ping(bus, f"p{i}", i))
        # garbage on the same key must not stop the peer's subscriber
        bus.publish_raw(m.PING.key, b"\xff\xfe not json", "benchtalk.Ping")
        bus.publish_raw(m.PING.key, b"{}", "benchtalk.Utterance")
        for i in range(10):
            bus.publish(m.PING, ping(bus, f"q{i}", 100 + i))
        # the peer's count arrives through a query to a queryable in the other process
        deadline_count = None
        for _ in range(200):
            reply = bus.request(m.ECHO, m.Ping(header=bus.header(m.ECHO, 0), payload="count"))
            deadline_count = int(reply.payload)
            if deadline_count == 60:
                break
            threading.Event().wait(0.02)
        assert deadline_count == 60
        assert reply.header.source == "peer"
    finally:
        peer.terminate()
        assert peer.wait(10) == 0


@pytest.mark.integration
def test_receive_what_another_process_publishes(router, bus):
    inbox = Inbox(bus, m.PING)
    peer = subprocess.Popen(
        [sys.executable, "-m", "tests.bench.bus_peer", "--connect", router.endpoint],
        cwd=ROOT,
        env=service_env(router.endpoint),
    )
    try:
        wait_alive(bus, {"peer"})
        bus.request(m.ECHO, m.Ping(header=bus.header(m.ECHO, 1000), payload="burst:5"))
        got = [inbox.get(where=lambda msg: msg.header.source == "peer") for _ in range(5)]
        assert [g.payload for g in got] == [f"peer-{i}" for i in range(5)]
        assert [g.header.seq for g in got] == list(range(5))
    finally:
        peer.terminate()
        peer.wait(10)


@pytest.mark.integration
def test_zenoh_bus_schema_rides_in_the_encoding(router):
    a = ZenohBus("a", conf=zenoh_config(connect=(router.endpoint,)))
    raw = []
    done = threading.Event()
    a.subscribe_raw(m.PING.key, lambda key, schema, payload: (raw.append(schema), done.set()))
    b = ZenohBus("b", conf=zenoh_config(connect=(router.endpoint,)))
    try:
        for _ in range(100):
            b.publish(m.PING, ping(b, "x"))
            if done.wait(0.05):
                break
        assert raw[0] == "benchtalk.Ping"
    finally:
        a.close()
        b.close()


def rgbd_frame(bus, width=640, height=480) -> m.RgbdImage:
    rng = np.random.default_rng(0)
    info = m.CameraInfo(
        width=width,
        height=height,
        fx=500.0,
        fy=500.0,
        cx=width / 2,
        cy=height / 2,
        position=(1.0, 0.0, 1.0),
        rotation=(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
    )
    return m.RgbdImage(
        header=bus.header(m.CAMERA_RGBD, 7),
        info=info,
        rgb=rng.integers(0, 256, (height, width, 3), dtype=np.uint8).tobytes(),
        depth=rng.random((height, width), dtype=np.float32).tobytes(),
    )


def test_a_camera_frame_travels_as_its_raw_bytes_after_a_typed_header():
    bus = MemoryBus("sim")
    got, raw = [], []
    bus.subscribe(m.CAMERA_RGBD, got.append)
    bus.subscribe_raw(m.CAMERA_RGBD.key, lambda key, schema, payload: raw.append(payload))
    frame = rgbd_frame(bus)
    bus.publish(m.CAMERA_RGBD, frame)
    assert got == [frame]
    pixels = len(frame.rgb) + len(frame.depth)  # 640 x 480 x (3 + 4) bytes
    assert pixels == 640 * 480 * 7
    assert pixels < len(raw[0]) < pixels + 1024  # the header and the camera: a few hundred bytes
    assert not m.is_json(raw[0]) and raw[0].find(frame.rgb) > 0 and raw[0].find(frame.depth) > 0
    json = m.encode(frame)
    assert len(json) > 1.33 * pixels  # what it was: base64 in JSON
    # a recording's JSON of the same frame decodes to the same message, and back
    assert m.decode(json, m.RgbdImage) == frame == m.decode(raw[0], m.RgbdImage)
    assert m.as_json(raw[0], m.RgbdImage) == json
    # every type without large byte fields stays JSON on the wire
    assert m.is_json(m.encode_wire(ping(bus, "x")))
    assert {c.__name__ for c in m.BINARY} == {"AudioChunk", "CameraImage", "RgbdImage"}


def test_a_binary_frame_that_is_garbage_is_a_bad_frame(caplog):
    bus = MemoryBus("a")
    got = []
    bus.subscribe(m.CAMERA_RGBD, got.append)
    frame = m.encode_wire(rgbd_frame(bus, 8, 6))
    with caplog.at_level(logging.WARNING):
        bus.publish_raw(m.CAMERA_RGBD.key, frame[: len(frame) // 2], "benchtalk.RgbdImage")
        bus.publish_raw(m.CAMERA_RGBD.key, b"\x93\x01\x02\x03", "benchtalk.RgbdImage")
        bus.publish_raw(m.CAMERA_RGBD.key, frame, "benchtalk.RgbdImage")
    assert len(got) == 1 and bus.counters.bad_frames == 2


@pytest.mark.integration
def test_a_camera_frame_over_zenoh_is_its_raw_bytes_named_msgpack(router):
    a = ZenohBus("a", conf=zenoh_config(connect=(router.endpoint,)))
    b = ZenohBus("sim", conf=zenoh_config(connect=(router.endpoint,)))
    frames = Inbox(a, m.CAMERA_RGBD)
    sizes = []
    encodings = []
    raw = threading.Event()

    def on_raw(s) -> None:
        sizes.append(len(s.payload.to_bytes()))
        encodings.append(str(s.encoding))
        raw.set()

    a.session.declare_subscriber(a.wire(m.CAMERA_RGBD.key), on_raw)
    try:
        frame = rgbd_frame(b)
        got = None
        for _ in range(100):  # until both subscriptions have reached the publisher
            b.publish(m.CAMERA_RGBD, frame)
            try:
                got = frames.get(timeout=0.2)
            except TimeoutError:
                continue
            if raw.wait(0.2):  # the raw subscriber's callback runs on a thread of its own
                break
        assert got == frame and sizes
        pixels = len(frame.rgb) + len(frame.depth)
        assert pixels < sizes[0] < 1.1 * pixels
        assert encodings[0] == "application/msgpack;benchtalk.RgbdImage"
    finally:
        a.close()
        b.close()
