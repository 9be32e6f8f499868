"""``uav-secrecy explore``: start the interactive explorer (the web framework is imported only here)."""

from __future__ import annotations

import os
import socket
import threading

import click

from ..validation import ScenarioError  # light: the CLI starts without NumPy (library modules load in the command)


def _bind(host: str, port: int) -> socket.socket:
    """Bind the listening socket ourselves, so a busy port or a bad host is a one-line ScenarioError."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, ValueError) as exc:
        raise ScenarioError("--host", f"cannot resolve {host!r:.60} ({exc}); use an address such as 127.0.0.1") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(addr)
        sock.listen(128)
    except OSError as exc:
        sock.close()
        if exc.errno in (98, 48, 10048):  # EADDRINUSE (Linux, macOS, Windows)
            raise ScenarioError("--port", f"port {port} on {host} is already in use; choose another with --port "
                                          "(--port 0 picks a free one)") from None
        if exc.errno in (13, 10013):
            raise ScenarioError("--port", f"no permission to listen on port {port}; use a port above 1023") from None
        raise ScenarioError("--host", f"cannot listen on {host}:{port} ({exc.strerror or exc}); "
                                      "use a local address such as 127.0.0.1") from None
    sock.setblocking(False)
    return sock


@click.command()
@click.argument("scenario", default="paper")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="TCP port (0: any free port; the URL is printed).")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on (keep 127.0.0.1 unless you mean to share the page).")
@click.option("--no-browser", is_flag=True, help="Do not open the page in a web browser.")
def explore(scenario: str, port: int, host: str, no_browser: bool) -> None:
    """Interactive explorer in the browser: drag nodes, change T, power, slot, mode and scheme, and see the
    optimal plan, the benchmark schemes, the quasi-stationary optimum and the certified gap update live.

    SCENARIO is a TOML file or a preset name (default: paper); it needs a [mission] table.
    """
    from ..scenario import load_scenario

    sc = load_scenario(scenario)
    if sc.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to explore a mobile flight")
    from .service import parse_request

    parse_request({"scenario": sc.to_dict()})  # the explorer's own limits (slots, nodes), as one line
    os.environ.setdefault("MPLBACKEND", "Agg")
    import uvicorn

    from .server import create_app

    sock = _bind(host, port)
    bound_port = sock.getsockname()[1]
    shown_host = f"[{host}]" if ":" in host else host
    url = f"http://{shown_host}:{bound_port}/"
    app = create_app(sc)
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="on")

    class Server(uvicorn.Server):
        async def shutdown(self, sockets=None) -> None:
            app.state.stop_workers()  # first: a running certificate must not hold the exit
            await super().shutdown(sockets=sockets)

    server = Server(config)

    def _open_when_ready() -> None:
        import time
        import webbrowser

        for _ in range(600):
            if server.started:
                webbrowser.open(url)
                return
            if server.should_exit:
                return
            time.sleep(0.05)

    interrupted = False
    try:  # from the moment the URL is shown, a Ctrl+C stops the explorer (it may come before the server runs)
        click.echo(f"uav-secrecy explorer on {url} (scenario '{sc.name}'; Ctrl+C to stop)")
        if host not in ("127.0.0.1", "localhost", "::1"):
            click.echo(f"note: listening on {host}: anyone who can reach this address can use the explorer", err=True)
        if not no_browser:
            threading.Thread(target=_open_when_ready, daemon=True).start()
        server.run(sockets=[sock])  # returns, or re-raises the Ctrl+C, once the server has shut down
    except KeyboardInterrupt:
        interrupted = True
    finally:
        sock.close()
    click.echo("explorer stopped")
    if interrupted:
        raise click.exceptions.Exit(130)  # Ctrl+C is how the server is stopped: status 130, no error line
