"""The installed product, used only through its prefix, as an engine programmer meets it.

`cmake --install` of the build into a fresh temporary prefix, then, against that prefix alone:
- the files an engine needs are there, and the server's and the evaluator's private headers not;
- libinbetween.so exports the inbetween_* functions and nothing else;
- tests/consumer (find_package(Inbetween CONFIG REQUIRED)) configures, compiles every installed
  header on its own, links the C++ targets and runs;
- examples/c builds with `pkg-config --cflags --libs inbetween`; `sample` prints the JSON that
  the installed `inbetween sample` prints, and `watch` the lines of `inbetween client watch --json`
  against the installed `inbetween serve` on 127.0.0.1, port 0;
- the installed Python client lists the demo's clips.

JSON is compared parsed, number for number: the tool prints with nlohmann-json, whose Grisu2
sometimes writes a longer form of the same double (0.9971958399999999 for 0.99719584), which the
examples' shortest form reads back as exactly.

Environment: INBETWEEN_BUILD_DIR, INBETWEEN_SOURCE_DIR, and INBETWEEN_SANITIZE_FLAGS (the
sanitizer flags of the build, for the programs built against its instrumented libraries).
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import unittest

BUILD = pathlib.Path(os.environ["INBETWEEN_BUILD_DIR"])
SOURCE = pathlib.Path(os.environ["INBETWEEN_SOURCE_DIR"])
SANITIZE_FLAGS = os.environ.get("INBETWEEN_SANITIZE_FLAGS", "").split()


def run(*args, env=None, cwd=None, timeout=120):
    done = subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, args))} exited {done.returncode}:\n"
                             f"{done.stdout[-2000:]}\n{done.stderr[-4000:]}")
    return done.stdout


class Server:
    """The installed `inbetween serve` on a free loopback port."""

    def __init__(self, tool, library):
        self.process = subprocess.Popen(
            [str(tool), "serve", "--listen", "127.0.0.1:0", "--library", str(library),
             "--log-level", "warn"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.process.stdout.readline()  # "inbetween serve: listening on HOST:PORT (…)"
        if "listening on" not in line:
            self.process.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.process.stderr.read()}")
        self.address = line.split("listening on ")[1].split()[0]

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        self.process.stdout.close()
        self.process.stderr.close()


class InstalledPrefix(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="inbetween_install_")
        cls.root = pathlib.Path(cls.tmp.name)
        cls.prefix = cls.root / "prefix"
        run("cmake", "--install", BUILD, "--prefix", cls.prefix)
        cls.tool = cls.prefix / "bin" / "inbetween"
        cls.env = dict(os.environ, PKG_CONFIG_PATH=str(cls.prefix / "lib" / "pkgconfig"),
                       LD_LIBRARY_PATH=str(cls.prefix / "lib"))
        cls.glb = pathlib.Path(run(cls.tool, "demo", "--out", cls.root / "demo").strip())

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def build_example(self, name):
        flags = run("pkg-config", "--cflags", "--libs", "inbetween", env=self.env).split()
        out = self.root / name
        run("cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", *SANITIZE_FLAGS,
            "-o", out, SOURCE / "examples" / "c" / f"{name}.c", *flags, "-lm", env=self.env)
        return out

    def test_installs_what_an_engine_needs_and_no_private_header(self):
        for path in ["bin/inbetween", "lib/libinbetween.so", "include/inbetween/inbetween.h",
                     "include/inbetween/batch/sample_job.h", "include/inbetween/client/client.h",
                     "include/inbetween/protocol/inbetween_generated.h",
                     "lib/cmake/Inbetween/InbetweenConfig.cmake", "lib/pkgconfig/inbetween.pc",
                     "share/inbetween/inbetween.fbs",
                     "share/inbetween/python/inbetween_client/__init__.py"]:
            self.assertTrue((self.prefix / path).exists(), path)
        installed = {p.name for p in (self.prefix / "include").rglob("*.h")}
        for private in ["outbox.h", "buffer_pool.h", "tick_stats.h", "playback.h",
                        "server_impl.h", "layout.h", "boundary.h", "demo_rig.h"]:
            self.assertNotIn(private, installed)

    def test_the_shared_library_exports_the_c_api_only(self):
        out = run("nm", "-D", "--defined-only", self.prefix / "lib" / "libinbetween.so")
        names = [line.split()[-1] for line in out.splitlines() if line.strip()]
        self.assertIn("inbetween_sample", names)
        self.assertIn("inbetween_poll", names)
        self.assertEqual([n for n in names if not n.startswith("inbetween_")], [])

    def test_consumer_project_builds_against_the_prefix_only(self):
        build = self.root / "consumer"
        flags = " ".join(SANITIZE_FLAGS)
        run("cmake", "-S", SOURCE / "tests" / "consumer", "-B", build, "-G", "Ninja",
            f"-DCMAKE_PREFIX_PATH={self.prefix}", "-DCMAKE_BUILD_TYPE=Release",
            f"-DCMAKE_CXX_FLAGS={flags}", f"-DCMAKE_C_FLAGS={flags}",
            f"-DCMAKE_EXE_LINKER_FLAGS={flags}", env=self.env)
        run("cmake", "--build", build, "--parallel", "2", env=self.env, timeout=300)
        self.assertEqual(run(build / "consumer", self.glb, env=self.env), "ok\n")

    def test_c_sample_prints_what_inbetween_sample_prints(self):
        sample = self.build_example("sample")
        for animation, times, loop in [("walk", "0,0.1,0.5,1.25", "clamp"),
                                       ("wave", "-1,0.33,7.5", "loop"),
                                       ("1", "2.2,0.05", "pingpong")]:
            ours = json.loads(run(sample, self.glb, animation, times, loop, env=self.env))
            tool = json.loads(run(self.tool, "sample", self.glb, "--animation", animation,
                                  f"--times={times}", "--loop", loop))
            self.assertEqual(ours, tool, (animation, times, loop))
            self.assertEqual(len(ours["samples"]), len(times.split(",")))
        # A wrong animation is an error naming the ones there are, and prints nothing.
        done = subprocess.run([sample, self.glb, "run", "0"], capture_output=True, text=True,
                              env=self.env, timeout=60)
        self.assertEqual(done.returncode, 1)
        self.assertEqual(done.stdout, "")
        self.assertIn("'walk'", done.stderr)

    def test_c_watch_prints_what_client_watch_prints(self):
        watch = self.build_example("watch")
        server = Server(self.tool, self.glb)
        try:
            count = 10
            tool = [json.loads(line) for line in run(
                self.tool, "client", "watch", "DemoRig/walk", "--server", server.address,
                "--count", str(count), "--json").splitlines()]
            ours = [json.loads(line) for line in run(
                watch, server.address, "DemoRig/walk", str(count), env=self.env).splitlines()]
            listed = run(sys.executable, "-m", "inbetween_client", "list", "--server",
                         server.address, env=dict(self.env, PYTHONPATH=str(
                             self.prefix / "share" / "inbetween" / "python")))
            names = [line.split("\t")[0] for line in listed.splitlines()]
            self.assertEqual(names, ["DemoRig/idle", "DemoRig/walk", "DemoRig/wave"])
        finally:
            server.stop()
        # The two subscriptions are sampled at different ticks, and a loaded server skips
        # ticks (the clip time then jumps), so frames are paired by clip time: a pair must agree
        # on every key the tool prints but the sequence and the server's tick and clock. Both
        # start at clip time 0, so at least that pair exists unless the poller skipped it.
        self.assertEqual([f["sequence"] for f in tool], list(range(count)))
        self.assertEqual(ours[-1]["sequence"], count - 1)
        sequences = [f["sequence"] for f in ours]
        self.assertEqual(sequences, sorted(set(sequences)))  # skips, never repeats
        by_time = {f["clip_time"]: f for f in tool}
        pairs = 0
        for frame in ours:
            want = by_time.get(frame["clip_time"])
            if want is None:
                continue
            pairs += 1
            for key, value in want.items():
                self.assertIn(key, frame)
                if key in ("sequence", "tick", "time_ns"):
                    self.assertIsInstance(frame[key], int, key)
                else:
                    self.assertEqual(frame[key], value, (key, frame["clip_time"]))
        self.assertGreaterEqual(pairs, 1, (sequences, [f["clip_time"] for f in ours]))

if __name__ == "__main__":
    unittest.main()
