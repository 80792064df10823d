"""A --scheduler address where something other than a Dask scheduler answers is refused within seconds, saying
what answered: a server that accepts and stays silent, an HTTP server (whose reply distributed would read as the
length of a 3 EiB message), a server that greets with a banner of its own. All on the loopback interface."""

import contextlib
import http.server
import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from drillnes.errors import SetupError
from drillnes.pools import check_scheduler


@pytest.fixture
def silent_server():
    """A port that accepts connections and never sends a byte."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.2)
    accepted, stop = [], threading.Event()

    def accept():
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                accepted.append(listener.accept()[0])

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield listener.getsockname()[1]
    stop.set()
    thread.join(timeout=5)
    for conn in accepted:
        conn.close()
    listener.close()


@pytest.fixture
def http_server():
    class Quiet(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()
    thread.join(timeout=5)


@pytest.fixture
def banner_server():
    """A port that greets each connection with a line of text, as an SSH server does."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.2)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn = listener.accept()[0]
            except TimeoutError:
                continue
            with conn:
                conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield listener.getsockname()[1]
    stop.set()
    thread.join(timeout=5)
    listener.close()


def refused_fast(port, reason, tmp_path):
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "drillnes.cli", "basins", "--grid", "3x3", "--t-end", "20"]
        + ["--scheduler", f"tcp://127.0.0.1:{port}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONWARNINGS="ignore"),
        timeout=120,
    )
    elapsed = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines == [f"drillnes: error: the scheduler address tcp://127.0.0.1:{port} {reason}"], r.stderr
    assert r.stdout == "" and os.listdir(tmp_path) == []
    assert elapsed < 15, elapsed  # distributed's client alone waited 97-117 s


def test_a_port_that_accepts_and_stays_silent_is_refused_within_seconds(silent_server, tmp_path):
    refused_fast(silent_server, "accepted the connection but did not answer as a Dask scheduler within 3 s", tmp_path)


def test_an_http_server_is_said_to_be_one_not_out_of_memory(http_server, tmp_path):
    refused_fast(http_server, "is not a Dask scheduler (it answered HTTP)", tmp_path)


def test_a_server_greeting_with_its_own_banner_is_quoted(banner_server):
    with pytest.raises(SetupError, match=r"is not a Dask scheduler \(it answered 'SSH-2.0-OpenSSH_9.6'\)"):
        check_scheduler(f"tcp://127.0.0.1:{banner_server}")
