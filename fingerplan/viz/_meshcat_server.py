"""The meshcat server of a live playback, listening on the loopback interface only.

meshcat's own server (``meshcat.servers.zmqserver``) binds its ZeroMQ socket to 127.0.0.1
but its web server to every interface; this runs the same bridge with the web server on
127.0.0.1 too. `start()` runs it in a process of its own and returns the process and the
ZeroMQ address a ``meshcat.Visualizer`` connects to.
"""

from __future__ import annotations

import subprocess
import sys

__all__ = ["HOST", "main", "start"]

HOST = "127.0.0.1"


def start() -> tuple[subprocess.Popen[bytes], str]:
    """The server in a new process (its own session, as meshcat's): ``(process, zmq_url)``.

    Raises:
        RuntimeError: the server exited before it said where it listens.
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "fingerplan.viz._meshcat_server"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    assert proc.stdout is not None  # piped above
    for raw in proc.stdout:
        line = raw.decode("utf-8").strip()
        if line.startswith("zmq_url="):
            proc.stdout.readline()  # web_url=...: the visualizer asks the server for it
            return proc, line.removeprefix("zmq_url=")
    proc.wait()
    raise RuntimeError(f"the meshcat server exited ({proc.returncode}) before it listened")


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
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
