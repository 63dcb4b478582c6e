"""A meshcat server whose lifetime we own: started in its own session, always stopped.

meshcat-python starts its server as a subprocess and only kills it from ``atexit``, which does
not run on SIGTERM or a hard exit; :class:`MeshcatServer` is a context manager that kills the
server's whole process group on leaving, whatever the reason.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import umsgpack
import zmq


class MeshcatServer:
    def __init__(self, startup_timeout: float = 30.0):
        self.startup_timeout = startup_timeout
        self.process: subprocess.Popen | None = None
        self.zmq_url = self.web_url = None
        self._context = self._socket = None

    def __enter__(self) -> MeshcatServer:
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def start(self):
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            self.zmq_url = self._read_line("zmq_url")
            self.web_url = self._read_line("web_url")
            self._context = zmq.Context()
            self._socket = self._context.socket(zmq.REQ)
            self._socket.setsockopt(zmq.RCVTIMEO, int(self.startup_timeout * 1000))
            self._socket.setsockopt(zmq.LINGER, 0)
            self._socket.connect(self.zmq_url)
        except BaseException:
            self.close()
            raise

    def _read_line(self, key: str) -> str:
        for raw in self.process.stdout:
            match = re.match(rf"^{key}=(.*)$", raw.decode("utf-8", "replace").strip())
            if match:
                return match.group(1)
        raise RuntimeError(f"the meshcat server exited before printing its {key}")

    def send(self, command: dict) -> None:
        self._socket.send_multipart([command["type"].encode(), command["path"].encode(), umsgpack.packb(command)])
        reply = self._socket.recv()
        if reply != b"ok":
            raise RuntimeError(f"meshcat server refused {command['type']}: {reply[:200]!r}")

    def send_all(self, commands) -> None:
        for command in commands:
            self.send(command)

    def scene_html(self) -> str:
        """The server's own static snapshot (used by tests to see what it holds)."""
        self._socket.send(b"get_scene")
        return self._socket.recv().decode("utf-8")

    def close(self):
        if self._socket is not None:
            self._socket.close(0)
            self._context.term()
            self._socket = self._context = None
        if self.process is not None and self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGTERM)
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
            except ProcessLookupError:
                pass
        if self.process is not None and self.process.stdout is not None:
            self.process.stdout.close()
