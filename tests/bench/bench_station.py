"""The operator's page (issue 33): how long a turn takes in the page, against the same turn
through `chat --connect` (deploy.chat.Conversation over the bus), on one router with the
sim, language, spatial, reasoning and motion services and the station as processes, and
headless Debian chromium on the page.

- tap -> candidate highlighted: a tap on a part in the top view (the canvas's click handler,
  fired by script at the part's pixel) and "select this one" typed; timed in the page (its
  performance clock) from the tap to the candidates' line naming the part (the top view is
  redrawn at the next frame). The reference: a Point and "select this one" over the bus,
  timed to the reasoner's reply. Two parts alternate, so every turn changes the candidates.
- typed line -> reply shown: "pick up a yellow object" submitted in the page's text box,
  timed in the page to the reply's line in the dialogue; the reference: the same line by
  Conversation.say, to its reply.

- end of speech -> reply shown: "pick up a yellow object" in the demo's voice
  (deploy.voices.DEMO_VOICE), played by chromium's fake microphone from a WAV that loops
  (the line, then silence); Talk pressed by script 0.3 s before the line (the silence the
  voice's audio starts with) and released 0.4 s after its last loud sample (the silence it
  ends with); timed in the page from that last loud sample (station.loudAt: when the
  microphone gave it to the page) to the reply's line. The reference: the same samples sent
  to the asr service over the bus (deploy.talk.Talker, the asr's WAV feed; chat --connect
  has no audio), stamped as just said, timed from the word's end (the samples after it
  counted back from the send) to the Reply on the bus. The asr's decode is in both.

Rounds alternate page and chat turns. p50 and p95 of each, and the ratios (page / chat) of
the per-round medians. No target: nothing was measured before to set one.
"""

from __future__ import annotations

import shutil
import subprocess
import time

from deploy.chat import Conversation
from deploy.talk import CHUNK_MS
from shared import messages as m
from shared.bus import ZenohBus, wall_ns, zenoh_config
from shared.scene import PAPER_SCENE
from tests.bench.common import Figure, Timings, median, quantile, start_module, stop
from tests.conftest import Router, free_port, wait_alive

SERVICES = ("sim", "spatial", "language", "reasoning", "motion", "asr")
LINE = "pick up a yellow object"
GAP_S = 2.5
"""Silence after the line in the looping WAV, seconds (a turn's reply comes in it)."""
TAP_JS = """
const [x, y, id, done] = arguments;
const c = document.getElementById("view"), r = c.getBoundingClientRect();
const p = window.station.pixel(x, y);
const before = document.querySelectorAll("#log .line.robot").length;
const t0 = performance.now();
c.dispatchEvent(new MouseEvent("click", {clientX: r.left + p.left, clientY: r.top + p.top, bubbles: true}));
document.getElementById("text").value = "select this one";
document.getElementById("typed").requestSubmit();
const look = () => {
  const t = document.getElementById("candidates").textContent;
  const replied = document.querySelectorAll("#log .line.robot").length > before;
  if (replied && t === "1 candidate: " + id) done(performance.now() - t0); else setTimeout(look, 0);
};
look();
"""
SAY_JS = """
const [text, done] = arguments;
const before = document.querySelectorAll("#log .line.robot").length;
const t0 = performance.now();
document.getElementById("text").value = text;
document.getElementById("typed").requestSubmit();
const look = () => {
  if (document.querySelectorAll("#log .line.robot").length > before) done(performance.now() - t0);
  else setTimeout(look, 0);
};
look();
"""
SPEAK_JS = """
const [gapMs, tailMs, done] = arguments;
const st = window.station, talk = document.querySelector('[data-testid="talk"]');
const robot = () => document.querySelectorAll("#log .line.robot").length;
let phase = 0, t0 = 0, before = 0;
const seen = st.loudAt;
const look = () => {
  const now = performance.now();
  if (phase === 0) {  // a word ends (the loop's line), quiet after it
    if (st.loudAt > seen && now - st.loudAt > 200) { t0 = st.loudAt; phase = 1; }
  } else if (phase === 1) {  // Talk pressed in the silence, 0.3 s before the next line
    if (now >= t0 + gapMs) {
      talk.dispatchEvent(new PointerEvent("pointerdown", {bubbles: true}));
      phase = 2; t0 = now;
    }
  } else if (phase === 2) {  // released once the line has been quiet for tailMs
    if (st.loudAt > t0 && now - st.loudAt >= tailMs) {
      before = robot(); t0 = st.loudAt;
      talk.dispatchEvent(new PointerEvent("pointerup", {bubbles: true}));
      phase = 3;
    }
  } else if (robot() > before) { done(performance.now() - t0); return; }
  setTimeout(look, 0);
};
look();
"""


def voice_line(folder):
    """The demo's voice saying LINE (16 kHz int16, its own silence around it), the WAV the fake
    microphone loops (the line then GAP_S of silence), and where the word starts and ends in
    the samples (seconds, a tenth of the peak)."""
    import numpy as np
    import soundfile as sf

    from deploy.voices import DEMO_VOICE, Speaker, voice_named
    from shared.audio import RATE_HZ

    samples = Speaker().render(LINE, voice_named(DEMO_VOICE))
    x = np.abs(samples.astype(np.float32))
    loud = np.nonzero(x > 0.1 * x.max())[0]
    start, end = float(loud[0]) / RATE_HZ, float(loud[-1] + 1) / RATE_HZ
    wav = folder / "line.wav"
    gap = np.zeros(int(GAP_S * RATE_HZ), samples.dtype)
    sf.write(str(wav), np.concatenate([samples, gap]), RATE_HZ, subtype="PCM_16")
    level = 0.1 * float(x.max()) / 32768.0
    return samples, wav, start, end, level


def browser(*extra: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium") or "chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900", *extra):
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)


def measure(rounds: int = 8, per_round: int = 5, spoken: int = 12) -> tuple[Timings, int, int]:
    """`rounds` rounds of `per_round` tap and typed turns each way, then `spoken` spoken turns
    each way (page and bus alternating)."""
    import tempfile
    from pathlib import Path

    from deploy.talk import Talker
    from shared.audio import RATE_HZ

    folder = Path(tempfile.mkdtemp(prefix="bench-station-"))
    samples, wav, word_start, word_end, level = voice_line(folder)
    length = len(samples) / RATE_HZ
    router = Router().start()
    port = free_port()
    args: dict[str, tuple[str, ...]] = {}
    procs = [
        start_module(
            f"services.{name}", router.endpoint, "--scene", str(PAPER_SCENE), *args.get(name, ())
        )
        for name in SERVICES
    ]
    procs.append(
        start_module(
            "services.station", router.endpoint, "--port", str(port), stdout=subprocess.DEVNULL
        )
    )
    bus = ZenohBus("bench", conf=zenoh_config(connect=(router.endpoint,)))
    driver = None
    try:
        wait_alive(bus, {*SERVICES, "station"}, timeout=180)
        conv = Conversation(bus, live=True, timeout=60)
        # the page's turns count on from the last turn it saw (chat's too): chat's jump ahead,
        # so no two turns share a number (a reply is matched to its turn)
        conv.turn = 10_000
        from shared.scene import load_scene

        scene = load_scene(PAPER_SCENE)
        parts = [scene.get("Y16"), scene.get("G11")]
        driver = browser(
            "--autoplay-policy=no-user-gesture-required",
            "--use-fake-ui-for-media-stream",
            "--use-fake-device-for-media-stream",
            f"--use-file-for-fake-audio-capture={wav}",
        )
        driver.set_script_timeout(90)
        driver.get(f"http://127.0.0.1:{port}/")
        deadline = time.monotonic() + 30
        while (
            not driver.execute_script("return window.station.view") and time.monotonic() < deadline
        ):
            time.sleep(0.05)
        k = {"page": 0, "chat": 0}

        def page_tap() -> float:
            p = parts[k["page"] % 2]
            k["page"] += 1
            return driver.execute_async_script(TAP_JS, p.position[0], p.position[1], p.id)

        def chat_tap() -> float:
            p = parts[k["chat"] % 2]
            k["chat"] += 1
            conv.turn += 100
            t0 = time.perf_counter()
            bus.publish(
                m.POINT, m.Point(header=bus.header(m.POINT, wall_ns()), position=p.position)
            )
            reply = conv.say("select this one")
            assert reply.candidates == (p.id,), reply
            return (time.perf_counter() - t0) * 1e3

        def page_say() -> float:
            return driver.execute_async_script(SAY_JS, "pick up a yellow object")

        def chat_say() -> float:
            conv.turn += 100
            t0 = time.perf_counter()
            reply = conv.say("pick up a yellow object")
            assert reply.text.startswith("I see five objects"), reply.text
            return (time.perf_counter() - t0) * 1e3

        variants = {
            "page tap": page_tap,
            "chat tap": chat_tap,
            "page say": page_say,
            "chat say": chat_say,
        }
        for fn in variants.values():  # warm up
            fn()
            fn()
        calls: dict[str, list[float]] = {n: [] for n in variants}
        per: dict[str, list[float]] = {n: [] for n in variants}
        for r in range(rounds):
            this: dict[str, list[float]] = {n: [] for n in variants}
            for i in range(per_round):
                order = list(variants)[(r + i) % 4 :] + list(variants)[: (r + i) % 4]
                for n in order:
                    this[n].append(float(variants[n]()))
            for n in variants:
                calls[n] += this[n]
                per[n].append(median(this[n]))
        # spoken: the page's microphone, and the same samples to the asr over the bus
        talker = Talker(bus)
        arrived: dict[int, float] = {}
        reply_handle = bus.subscribe(
            m.REPLY, lambda r: arrived.setdefault(r.turn, time.perf_counter())
        )
        driver.execute_script(f"window.station.loud = {level}")
        driver.execute_async_script(
            "const done = arguments[0]; window.station.openMic().then(() => done(true))"
        )
        loop_s = length + GAP_S
        gap_ms = 1000 * (loop_s - (word_end - word_start) - word_start)
        tail_ms = 1000 * (length - word_end)

        def page_speak() -> float:
            return driver.execute_async_script(SPEAK_JS, gap_ms, tail_ms)

        def chat_speak() -> float:
            conv.turn += 100
            turn = conv.turn
            chunk_ns = CHUNK_MS * 1_000_000
            n = max(1, -(-len(samples) // (RATE_HZ * CHUNK_MS // 1000)))
            stamp = wall_ns() - (n - 1) * chunk_ns  # its last chunk: now
            said = time.perf_counter()
            talker.say_samples(samples, turn=turn, stamp_ns=stamp, timeout=60)
            deadline = time.monotonic() + 60
            while turn not in arrived and time.monotonic() < deadline:
                time.sleep(0.001)
            assert turn in arrived, f"no reply to the spoken turn {turn}"
            return (arrived[turn] - (said - (length - word_end))) * 1e3

        spoken_variants = {"page speak": page_speak, "chat speak": chat_speak}
        for fn in spoken_variants.values():  # warm up (the recogniser's first decode)
            fn()
        for n in spoken_variants:
            calls[n], per[n] = [], []
        for r in range(spoken):
            order = list(spoken_variants)[r % 2 :] + list(spoken_variants)[: r % 2]
            for n in order:
                calls[n].append(float(spoken_variants[n]()))
        for n in spoken_variants:  # rounds of 3 turns each way
            per[n] = [median(calls[n][i : i + 3]) for i in range(0, len(calls[n]), 3)]
        reply_handle.close()
        talker.close()
        reps = {n: 1 for n in calls}
        return Timings(calls, per, reps), rounds * per_round, spoken
    finally:
        if driver is not None:
            driver.quit()
        bus.close()
        stop(procs, router)


def run() -> list[Figure]:
    if shutil.which("chromium") is None or shutil.which("chromedriver") is None:
        raise RuntimeError("needs Debian's chromium and chromium-driver (deploy/setup.sh)")
    t, n, spoken = measure()
    figures = []
    for what, page, chat in (
        ("tap -> candidate highlighted", "page tap", "chat tap"),
        ("typed line -> reply shown", "page say", "chat say"),
        ("end of speech -> reply shown", "page speak", "chat speak"),
    ):
        count = spoken if page == "page speak" else n
        ref = (
            "the same audio to the asr over the bus (chat --connect has no audio)"
            if page == "page speak"
            else "the same turn through chat --connect (Conversation on the bus)"
        )
        value, spread = t.ratio(page, chat)
        figures.append(
            Figure(
                f"{what}, p50, in the same turn through chat --connect",
                value,
                "x",
                note=f"{count} turns each; page p50 {t.median(page):.3g} ms, "
                f"p95 {quantile(t.calls[page], 0.95):.3g} ms; chat p50 {t.median(chat):.3g} ms, "
                f"p95 {quantile(t.calls[chat], 0.95):.3g} ms",
                reference=ref,
                spread=spread,
            )
        )
        p95 = quantile(t.calls[page], 0.95) / quantile(t.calls[chat], 0.95)
        figures.append(
            Figure(
                f"{what}, p95, in the same turn through chat --connect",
                p95,
                "x",
                reference=ref,
            )
        )
        figures.append(Figure(f"{what} in the page, p50", t.median(page), "ms"))
        figures.append(Figure(f"{what} in the page, p95", quantile(t.calls[page], 0.95), "ms"))
    return figures


if __name__ == "__main__":
    for f in run():
        print(f"{f.name}: {f.measured:.4g} {f.unit} {f.note}")
