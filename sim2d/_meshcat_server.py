"""Run meshcat's ZMQ/websocket bridge bound to the loopback interface only.

meshcat-python 0.3.2 binds its ZMQ socket to 127.0.0.1 but lets tornado listen for
the web page on every interface (``app.listen(port)`` without an address). This
entry point starts the same bridge with both sockets on 127.0.0.1 and prints
``zmq_url=...`` and ``web_url=...`` like ``python -m meshcat.servers.zmqserver``.
Started and terminated by :class:`sim2d.overlay.Overlay`; not a public API.
"""

from __future__ import annotations

import sys


def main() -> int:
    from meshcat.servers import zmqserver

    original = zmqserver.ZMQWebSocketBridge.make_app

    def make_app(self):  # noqa: ANN001, ANN202 - meshcat's own signature
        app = original(self)
        listen = app.listen

        def listen_loopback(port, **kwargs):  # noqa: ANN001, ANN202
            kwargs.setdefault("address", "127.0.0.1")
            return listen(port, **kwargs)

        app.listen = listen_loopback
        return app

    zmqserver.ZMQWebSocketBridge.make_app = make_app
    bridge = zmqserver.ZMQWebSocketBridge(host="127.0.0.1")
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
