"""The meshcat server of a live playback, listening on the loopback interface only.

meshcat's own server (``meshcat.servers.zmqserver``) binds its ZeroMQ socket to 127.0.0.1
but its web server to every interface; this runs the same bridge with the web server on
127.0.0.1 too. `start()` runs it in a process of its own and returns the process and the
ZeroMQ address a ``meshcat.Visualizer`` connects to.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
from typing import IO, cast

from fingerplan.errors import ModelError

__all__ = ["HOST", "main", "start"]

HOST = "127.0.0.1"


def start() -> tuple[subprocess.Popen[bytes], str]:
    """The server in a new process (its own session, as meshcat's): ``(process, zmq_url)``.

    The process is killed when this one exits (as meshcat's own is); its output after the
    addresses is not read (its log goes nowhere, so it never blocks on a full pipe).

    Raises:
        ModelError: the server exited before it said where it listens (its last words).
    """
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "fingerplan.viz._meshcat_server"],
            stdout=subprocess.PIPE,
            stderr=log,
            start_new_session=True,
        )
        atexit.register(_stop, proc)
        stdout = cast(IO[bytes], proc.stdout)  # piped above
        for raw in stdout:
            line = raw.decode("utf-8").strip()
            if line.startswith("zmq_url="):
                stdout.readline()  # web_url=...: the visualizer asks the server for it
                stdout.close()
                return proc, line.removeprefix("zmq_url=")
        proc.wait()
        log.seek(0)
        words = log.read().decode("utf-8", "replace").strip().splitlines()[-1:] or ["no output"]
    raise ModelError(f"the meshcat server exited ({proc.returncode}) before it listened: {words[0]}")


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def main() -> None:
    """Serve (the bridge of ``meshcat.servers.zmqserver``, both sockets on `HOST`) until interrupted."""
    import tornado.web
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    listen = tornado.web.Application.listen

    def on_loopback(self: tornado.web.Application, port: int, address: str = HOST, **options: object) -> object:
        return listen(self, port, address=HOST, **options)  # type: ignore[arg-type]

    tornado.web.Application.listen = on_loopback  # type: ignore[method-assign,assignment]
    bridge = ZMQWebSocketBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stderr = open(os.devnull, "w")
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
