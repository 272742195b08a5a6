"""meshcat's ZeroMQ/websocket server, bound to the loopback interface only.

meshcat's own server binds its ZeroMQ socket to 127.0.0.1 but its web server to every interface.
This entry point (``python -m vffasa.viz._server [--port PORT]``) runs the same server with the web
server on 127.0.0.1, so a replay is not exposed to the network. It prints ``zmq_url=...`` and
``web_url=...`` on its first two lines, as meshcat's server does.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from typing import Any

from vffasa.orphans import exit_when_parent_dies

__all__ = ["main"]

#: The only address the web server listens on.
HOST = "127.0.0.1"


def main(argv: list[str] | None = None) -> int:
    """Run the loopback server until interrupted."""
    from meshcat.servers import zmqserver

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=None, help="web server port (default: 7000+)")
    parser.add_argument(
        "--parent", type=int, default=None, help="process id to exit with (default: the parent)"
    )
    args = parser.parse_args(argv)
    exit_when_parent_dies(args.parent)  # no server outlives a killed viewer, holding its port

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen

            def listen_loopback(port: int, **kwargs: Any) -> Any:
                return listen(port, address=HOST, **kwargs)

            app.listen = listen_loopback
            return app

    try:
        bridge = LoopbackBridge(host=HOST, port=args.port)
    except OSError as exc:  # only with --port: without it meshcat tries the next ports
        print(f"cannot listen on {HOST}:{args.port}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
