"""The scene a node asks for as it starts (SCENE_GET) reaches its core on the bus's dispatcher
thread, where SCENE and every other callback reach it, never from the thread that called
activate: motion, spatial and reasoning, each on a real Zenoh bus with the scene served by
another peer. (Loading the first grammar from the main thread beside one from the dispatcher
broke pocketsphinx once, and the reasoner's knowledge base came out 106 facts off once after
a restart: test_asr_integration, services/reasoning/node.py.)"""

from __future__ import annotations

import threading

import pytest

from shared.messages import SCENE_GET
from shared.scene import PAPER_SCENE, scene_state

pytestmark = pytest.mark.integration


def motion(bus):
    from services.motion.config import MotionConfig
    from services.motion.node import MotionNode

    node = MotionNode(bus, MotionConfig())
    return node, node.core, "on_scene"


def spatial(bus):
    from services.spatial.config import load_config
    from services.spatial.node import SpatialNode

    node = SpatialNode(bus, load_config())
    return node, node, "_on_scene"


def reasoning(bus):
    from services.reasoning.node import build_node

    node = build_node(bus)
    return node, node, "on_scene"


@pytest.mark.timeout(120)
@pytest.mark.parametrize("build", [motion, spatial, reasoning], ids=lambda f: f.__name__)
def test_the_scene_asked_for_at_start_reaches_the_core_on_the_callbacks_thread(build, router, bus):
    from shared.bus import ZenohBus, zenoh_config

    state = scene_state(PAPER_SCENE, source="sim")
    asked = threading.Event()

    def serve(_req):
        asked.set()
        return state

    served = bus.serve(SCENE_GET, serve)
    name = build.__name__
    node_bus = ZenohBus(name, conf=zenoh_config(connect=(router.endpoint,)))
    try:
        node, owner, attr = build(node_bus)
        threads, got = [], threading.Event()
        original = getattr(owner, attr)

        def recorded(msg):
            threads.append(threading.current_thread().name)
            out = original(msg)
            got.set()
            return out

        setattr(owner, attr, recorded)
        node.activate()
        assert asked.is_set(), "activate did not ask for the scene"
        assert got.wait(30), "the scene never reached the core"
        assert threads == [f"bus-{name}"], threads
        node.close()
    finally:
        node_bus.close()
        served.close()
