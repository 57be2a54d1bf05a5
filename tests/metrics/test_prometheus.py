"""The server's /metrics as Prometheus itself reads it: Debian's `prometheus` scrapes a real
`inbetween serve` every second while a client streams, and a metric is read back through its
HTTP API; Debian's `promtool check metrics` lints the exposition text. Everything listens on
127.0.0.1, every wait is bounded, and both processes this test starts are stopped by it.
Skipped, saying so, where prometheus is not installed (scripts/setup installs it).
"""

import json
import os
import selectors
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import unittest
import urllib.error
import urllib.parse
import urllib.request

INBETWEEN = os.environ["INBETWEEN_BIN"]
PROMETHEUS = shutil.which("prometheus")
PROMTOOL = shutil.which("promtool")
# How long Prometheus gets to start, scrape and answer with a value.
DEADLINE_S = 30


def free_loopback_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_lines(process, count, timeout_s):
    """Up to count lines of the process's stdout, waiting at most timeout_s in all. Reads the
    pipe itself: a buffered readline would take later lines out of select()'s sight."""
    fd = process.stdout.fileno()
    data, deadline = b"", time.monotonic() + timeout_s
    with selectors.DefaultSelector() as selector:
        selector.register(fd, selectors.EVENT_READ)
        while data.count(b"\n") < count and time.monotonic() < deadline:
            if selector.select(timeout=max(0.0, deadline - time.monotonic())):
                chunk = os.read(fd, 4096)
                if not chunk:
                    break
                data += chunk
    return data.decode(errors="replace").splitlines()[:count]


def stop(process):
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


def http_get(url, timeout_s=5):
    with urllib.request.urlopen(url, timeout=timeout_s) as response:
        return response.status, response.headers.get("Content-Type"), response.read().decode()


@unittest.skipIf(PROMETHEUS is None,
                 "prometheus is not installed (scripts/setup installs Debian's package)")
class PrometheusScrape(unittest.TestCase):
    def setUp(self):
        self.processes = []
        self.tmp = tempfile.TemporaryDirectory(prefix="inbetween-prometheus-")
        self.addCleanup(self.tmp.cleanup)
        self.addCleanup(self.stop_all)
        self.server_log = open(os.path.join(self.tmp.name, "serve.log"), "w")
        self.addCleanup(self.server_log.close)
        server = self.start([INBETWEEN, "serve", "--listen", "127.0.0.1:0",
                             "--http-listen", "127.0.0.1:0", "--log-level", "warn"],
                            stdout=subprocess.PIPE, stderr=self.server_log)
        lines = read_lines(server, 4, 10)
        listening = [line for line in lines if "listening on " in line]
        viewer = [line for line in lines if line.startswith("viewer:")]
        if not listening or not viewer:
            self.fail(f"inbetween serve did not start: {lines!r}")
        self.tcp = listening[0].split("listening on ")[1].split()[0]
        self.http = viewer[0].split("http://")[1].split("/")[0]

    def start(self, args, **kwargs):
        process = subprocess.Popen(args, **kwargs)
        self.processes.append(process)
        return process

    def stop_all(self):
        for process in reversed(self.processes):
            stop(process)
            if process.stdout:
                process.stdout.close()

    def start_prometheus(self):
        """Prometheus scraping the server's HTTP port every second; its API's base URL."""
        config = os.path.join(self.tmp.name, "prometheus.yml")
        with open(config, "w") as f:
            f.write("global:\n"
                    "  scrape_interval: 1s\n"
                    "  evaluation_interval: 1s\n"
                    "scrape_configs:\n"
                    "  - job_name: inbetween\n"
                    "    metrics_path: /metrics\n"
                    "    static_configs:\n"
                    f"      - targets: ['{self.http}']\n")
        # A free port now may be taken by the time Prometheus binds it: then try another.
        for _ in range(3):
            port = free_loopback_port()
            log = open(os.path.join(self.tmp.name, f"prometheus-{port}.log"), "w")
            self.addCleanup(log.close)
            process = self.start(
                [PROMETHEUS, f"--config.file={config}",
                 f"--storage.tsdb.path={os.path.join(self.tmp.name, f'data-{port}')}",
                 f"--web.listen-address=127.0.0.1:{port}", "--log.level=warn"],
                stdout=log, stderr=subprocess.STDOUT)
            base = f"http://127.0.0.1:{port}"
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline and process.poll() is None:
                try:
                    if http_get(base + "/-/ready", 1)[0] == 200:
                        return base
                except (urllib.error.URLError, ConnectionError, OSError):
                    pass
                time.sleep(0.2)
            stop(process)
        with open(log.name) as f:
            self.fail(f"prometheus did not become ready: {f.read()[-2000:]}")

    def query(self, base, expression):
        url = base + "/api/v1/query?" + urllib.parse.urlencode({"query": expression})
        status, _, body = http_get(url)
        self.assertEqual(status, 200)
        answer = json.loads(body)
        self.assertEqual(answer["status"], "success", answer)
        return answer["data"]["result"]

    def test_prometheus_reads_frames_sent_back(self):
        # A client streams a clip, so frames_sent keeps growing.
        self.start([INBETWEEN, "client", "watch", "DemoRig/walk", "--server", self.tcp,
                    "--count", "0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        base = self.start_prometheus()
        deadline = time.monotonic() + DEADLINE_S
        frames = 0.0
        while time.monotonic() < deadline:
            result = self.query(base, "inbetween_frames_sent_total")
            if result:
                self.assertEqual(result[0]["metric"]["job"], "inbetween")
                self.assertEqual(result[0]["metric"]["instance"], self.http)
                frames = float(result[0]["value"][1])
                if frames > 0:
                    break
            time.sleep(0.5)
        self.assertGreater(frames, 0, f"no inbetween_frames_sent_total > 0 within {DEADLINE_S} s")
        up = self.query(base, 'up{job="inbetween"}')
        self.assertEqual([float(r["value"][1]) for r in up], [1.0])
        # The histogram as Prometheus stored it: as many ticks in +Inf as counted.
        ticks = self.query(base, 'inbetween_tick_duration_seconds_bucket{le="+Inf"}')
        self.assertEqual(len(ticks), 1)
        self.assertGreater(float(ticks[0]["value"][1]), 0)
        subscriptions = self.query(base, "inbetween_subscriptions")
        self.assertEqual([float(r["value"][1]) for r in subscriptions], [1.0])

    @unittest.skipIf(PROMTOOL is None, "promtool is not installed (Debian's prometheus has it)")
    def test_promtool_finds_nothing_to_lint(self):
        status, content_type, body = http_get(f"http://{self.http}/metrics")
        self.assertEqual(status, 200)
        self.assertEqual(content_type, "text/plain; version=0.0.4; charset=utf-8")
        lint = subprocess.run([PROMTOOL, "check", "metrics"], input=body, capture_output=True,
                              text=True, timeout=30)
        self.assertEqual(lint.returncode, 0, lint.stdout + lint.stderr)
        self.assertEqual(lint.stdout.strip() + lint.stderr.strip(), "")


if __name__ == "__main__":
    unittest.main()
