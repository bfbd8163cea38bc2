"""A TCP relay that delays every byte by a fixed time each way, for the network tests on a kernel
without tc netem (tests/netns.py): `python -m tests.delay_relay LISTEN_HOST:PORT TO_HOST:PORT
DELAY_MS`. Bytes keep their order; each chunk read is written DELAY_MS after it was read."""

from __future__ import annotations

import asyncio
import sys
import time


async def pump(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay: float) -> None:
    queue: asyncio.Queue = asyncio.Queue()

    async def later() -> None:
        while True:
            due, data = await queue.get()
            if data is None:
                break
            wait = due - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            writer.write(data)
            await writer.drain()
        writer.close()

    sender = asyncio.create_task(later())
    try:
        while data := await reader.read(65536):
            queue.put_nowait((time.monotonic() + delay, data))
    except (ConnectionError, OSError):
        pass
    queue.put_nowait((0.0, None))
    try:
        await sender
    except (ConnectionError, OSError):
        pass


async def main(listen: str, to: str, delay_ms: float) -> None:
    lhost, lport = listen.rsplit(":", 1)
    thost, tport = to.rsplit(":", 1)
    delay = delay_ms / 1000.0

    async def on_client(r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        try:
            ur, uw = await asyncio.open_connection(thost, int(tport))
        except OSError:
            w.close()
            return
        await asyncio.gather(pump(r, uw, delay), pump(ur, w, delay))

    server = await asyncio.start_server(on_client, lhost, int(lport))
    print(f"relaying {listen} -> {to} delay={delay_ms:g}ms", flush=True)
    async with server:
        await server.serve_forever()


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], sys.argv[2], float(sys.argv[3])))
