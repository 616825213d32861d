"""An existing scheduler's address: checked for form before anything connects, and the
connection, Dask's handshake included, bounded by --connect-timeout; what answers and is
not a Dask scheduler (a web server, a listener that never speaks, other bytes) is one line."""

import http.server
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sph_core.study import engine

ROOT = Path(__file__).resolve().parent.parent


def sweep_cli(tmp_path, *args, timeout=90):
    out = tmp_path / "records"
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "sph_core.study.sweep", "stiffness", "--quick", "--out", str(out), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    return proc.returncode, proc.stdout, proc.stderr, time.monotonic() - t0, out


@pytest.mark.parametrize(
    "address,hint",
    [
        ("http://127.0.0.1:8787", "http:// is a web address"),
        ("http://127.0.0.1:8787/status", "http:// is a web address"),
        ("notaurl", ""),
        ("tcp://127.0.0.1", ""),
        ("tcp://127.0.0.1:99999", ""),
        ("tcp://:8786", ""),
        ("udp://127.0.0.1:8786", ""),
        ("tcp://a b:8786", ""),
    ],
)
def test_a_malformed_address_is_named_before_anything_connects(tmp_path, address, hint):
    with pytest.raises(engine.InputError, match="is not a Dask scheduler address: give tcp://HOST:PORT"):
        engine.check_address(address)
    code, stdout, err, took, out = sweep_cli(tmp_path, "--scheduler", address, "--connect-timeout", "30")
    assert code == 2 and took < 30 and stdout == "", (code, took, err)
    assert err.count("\n") == 1 and "is not a Dask scheduler address" in err and hint in err, err
    assert "no Dask scheduler answered" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:8786", "127.0.0.1:8786", "tls://host.example:1", "tcp://[::1]:8786"]
)
def test_scheduler_addresses_of_every_form_dask_takes_pass(address):
    assert engine.check_address(address) == address


class _Server:
    """A local TCP server on a free port: ``kind`` "http" (a web server), "silent" (accepts
    and never answers), "bytes" (answers every connection with bytes that are no Dask frame)."""

    def __init__(self, kind):
        self.kind = kind
        if kind == "http":
            self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
            self.port = self.httpd.server_address[1]
            threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
            return
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.held = []
        threading.Thread(target=self.serve, daemon=True).start()

    def serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.held.append(conn)  # kept open: the silent one never answers, never closes
            if self.kind == "bytes":
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" + b"\xff" * 64)

    def close(self):
        if self.kind == "http":
            self.httpd.shutdown()
            self.httpd.server_close()
        else:
            self.sock.close()
            for c in self.held:
                c.close()


@pytest.mark.parametrize(
    "kind,needle",
    [
        ("http", "Dask"),  # a web server's 400 is read as a frame length: no answer, or no Dask message
        ("silent", "within 3 s (--connect-timeout): nothing there completed Dask's handshake"),
        ("bytes", "is not a Dask scheduler"),
    ],
)
def test_what_answers_and_is_not_dask_is_one_line_within_the_timeout(tmp_path, kind, needle):
    server = _Server(kind)
    try:
        address = f"tcp://127.0.0.1:{server.port}"
        code, stdout, err, took, out = sweep_cli(tmp_path, "--scheduler", address, "--connect-timeout", "3")
    finally:
        server.close()
    assert code == 2 and took < 30 and stdout == "", (code, took, err)
    assert err.count("\n") == 1 and "Traceback" not in err and needle in err and address in err, err
    assert ("is not a Dask scheduler" in err) or ("no Dask scheduler answered" in err and "within 3 s" in err), err
    assert not out.exists() or not list(out.iterdir())
