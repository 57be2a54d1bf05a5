"""The C API from another language's FFI: Python's ctypes loads libinbetween.so (no compiled
binding) and checks what it samples against `inbetween sample` on the same file, an independent
path (the tool's own glTF import and reference evaluator, printed as JSON).

Environment: INBETWEEN_LIBRARY (the .so), INBETWEEN_BIN (the tool). Skipped (exit 77) in a
sanitizer build: its libinbetween.so needs the ASan runtime loaded first, into an uninstrumented
Python, and LD_PRELOADing it makes the leak checker report the interpreter's own allocations.
"""

import ctypes
import json
import os
import struct
import subprocess
import sys
import tempfile
import unittest

if os.environ.get("INBETWEEN_SANITIZE"):
    print("skipped: ctypes cannot load a sanitizer build's libinbetween.so (see the docstring)")
    sys.exit(77)

INBETWEEN = os.environ["INBETWEEN_BIN"]
lib = ctypes.CDLL(os.environ["INBETWEEN_LIBRARY"])


class Transform(ctypes.Structure):
    _fields_ = [("translation", ctypes.c_float * 3), ("rotation", ctypes.c_float * 4),
                ("scale", ctypes.c_float * 3)]


class ClipInfo(ctypes.Structure):
    _fields_ = [("start_time_s", ctypes.c_double), ("duration_s", ctypes.c_double),
                ("joint_count", ctypes.c_uint32), ("float_count", ctypes.c_uint32),
                ("channel_count", ctypes.c_uint32)]


class Channel(ctypes.Structure):
    _fields_ = [("joint", ctypes.c_uint32), ("path", ctypes.c_int),
                ("components", ctypes.c_uint32), ("float_offset", ctypes.c_int32)]


P = ctypes.POINTER
lib.inbetween_last_error.restype = ctypes.c_char_p
lib.inbetween_version.restype = ctypes.c_char_p
lib.inbetween_library_open.argtypes = [ctypes.c_char_p, P(ctypes.c_void_p)]
lib.inbetween_library_close.argtypes = [ctypes.c_void_p]
lib.inbetween_library_find_clip.argtypes = [ctypes.c_void_p, ctypes.c_char_p, P(ctypes.c_uint32)]
lib.inbetween_clip_get_info.argtypes = [ctypes.c_void_p, ctypes.c_uint32, P(ClipInfo)]
lib.inbetween_clip_channel.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32,
                                       P(Channel)]
lib.inbetween_clip_sample_channels.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_double,
                                               ctypes.c_int, P(ctypes.c_float), ctypes.c_size_t]
lib.inbetween_instance_create.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_int,
                                          P(ctypes.c_void_p)]
lib.inbetween_instance_destroy.argtypes = [ctypes.c_void_p]
lib.inbetween_sample.argtypes = [P(ctypes.c_void_p), P(ctypes.c_double), ctypes.c_size_t,
                                 P(Transform), ctypes.c_size_t, ctypes.c_size_t,
                                 P(ctypes.c_float), ctypes.c_size_t, ctypes.c_size_t]
LOOP = 1  # INBETWEEN_LOOP_LOOP
PATHS = ["translation", "rotation", "scale", "weights", "property"]


def as_float(x):
    return struct.unpack("f", struct.pack("f", x))[0]


class CtypesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.glb = subprocess.run([INBETWEEN, "demo", "--out", cls.tmp.name], check=True,
                                 capture_output=True, text=True, timeout=60).stdout.strip()
        cls.library = ctypes.c_void_p()
        status = lib.inbetween_library_open(cls.glb.encode(), ctypes.byref(cls.library))
        assert status == 0, lib.inbetween_last_error()

    @classmethod
    def tearDownClass(cls):
        lib.inbetween_library_close(cls.library)
        cls.tmp.cleanup()

    def expected(self, times):
        return json.loads(subprocess.run(
            [INBETWEEN, "sample", self.glb, "--animation", "walk",
             "--times=" + ",".join(map(repr, times)), "--loop", "loop"],
            check=True, capture_output=True, text=True, timeout=60).stdout)

    def clip(self):
        clip = ctypes.c_uint32()
        self.assertEqual(lib.inbetween_library_find_clip(self.library, b"walk",
                                                         ctypes.byref(clip)), 0)
        info = ClipInfo()
        self.assertEqual(lib.inbetween_clip_get_info(self.library, clip, ctypes.byref(info)), 0)
        return clip, info

    def test_version_is_the_header_s(self):
        self.assertEqual(lib.inbetween_abi_version(), 1)
        self.assertRegex(lib.inbetween_version().decode(), r"^\d+\.\d+\.\d+$")

    def test_instances_sampled_in_one_call_match_inbetween_sample(self):
        clip, info = self.clip()
        times = [0.0, 0.1, 0.37, 0.5, 1.9, -0.25]
        instances = (ctypes.c_void_p * len(times))()
        for k in range(len(times)):
            instance = ctypes.c_void_p()
            self.assertEqual(lib.inbetween_instance_create(self.library, clip, LOOP,
                                                           ctypes.byref(instance)), 0)
            instances[k] = instance
        stride = info.joint_count
        poses = (Transform * (stride * len(times)))()
        status = lib.inbetween_sample(instances, (ctypes.c_double * len(times))(*times),
                                      len(times), poses, stride, len(poses), None, 0, 0)
        self.assertEqual(status, 0, lib.inbetween_last_error())
        expected = self.expected(times)
        for k, sample in enumerate(expected["samples"]):
            for channel in sample["channels"]:
                got = list(getattr(poses[k * stride + channel["node"]], channel["path"]))
                want = channel["value"]
                if channel["path"] == "rotation" and sum(a * b for a, b in zip(got, want)) < 0:
                    want = [-v for v in want]  # q and -q are one rotation
                for g, w in zip(got, want):
                    self.assertAlmostEqual(g, w, delta=5e-5, msg=f"{channel} at {times[k]}")
        for instance in instances:
            lib.inbetween_instance_destroy(instance)

    def test_reference_channels_are_the_tool_s_values_exactly(self):
        clip, info = self.clip()
        channels = []
        for c in range(info.channel_count):
            channel = Channel()
            self.assertEqual(lib.inbetween_clip_channel(self.library, clip, c,
                                                        ctypes.byref(channel)), 0)
            channels.append(channel)
        values = (ctypes.c_float * sum(c.components for c in channels))()
        for t, sample in zip([0.2, 0.85], self.expected([0.2, 0.85])["samples"]):
            self.assertEqual(lib.inbetween_clip_sample_channels(self.library, clip, t, LOOP,
                                                                values, len(values)), 0)
            at = 0
            for channel, printed in zip(channels, sample["channels"]):
                self.assertEqual((channel.joint, PATHS[channel.path]),
                                 (printed["node"], printed["path"]))
                self.assertEqual(list(values[at:at + channel.components]),
                                 [as_float(v) for v in printed["value"]])
                at += channel.components

    def test_errors_come_back_as_codes_and_messages(self):
        library = ctypes.c_void_p()
        missing = os.path.join(self.tmp.name, "missing.glb").encode()
        self.assertEqual(lib.inbetween_library_open(missing, ctypes.byref(library)), 4)
        self.assertIn(b"missing.glb", lib.inbetween_last_error())
        clip = ctypes.c_uint32()
        self.assertEqual(lib.inbetween_library_find_clip(self.library, b"run",
                                                         ctypes.byref(clip)), 3)
        self.assertIn(b"'walk'", lib.inbetween_last_error())


if __name__ == "__main__":
    unittest.main()
