"""Tests of scripts/setup and scripts/check-setup.

check-setup is run on setup lists and source trees made here, so each test knows what must be
reported: a list without a package the build includes (this build's own dependency records say
which), a tree running a program whose package is not listed, a find_program() of a program the
check does not know. setup is run with fake dpkg-query, id and apt-get on PATH, so that "not root
and no sudo" and "everything present" can be tested on any machine.
"""

import os
import pathlib
import shutil
import subprocess
import tempfile
import textwrap
import unittest

SOURCE = pathlib.Path(os.environ["INBETWEEN_SOURCE_DIR"])
BUILD = pathlib.Path(os.environ["INBETWEEN_BUILD_DIR"])
SETUP = SOURCE / "scripts" / "setup"
CHECK = SOURCE / "scripts" / "check-setup"


def listed():
    return subprocess.run(["bash", str(SETUP), "--list"], check=True, capture_output=True,
                          text=True).stdout.split()


def write(path: pathlib.Path, text: str, executable=False):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    if executable:
        path.chmod(0o755)


class CheckSetupTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = pathlib.Path(self.tmp.name)
        # A tree that runs flatc (as the real one does) and nothing else.
        self.tree = self.dir / "tree"
        write(self.tree / "CMakeLists.txt", "find_program(FLATC flatc REQUIRED)\n")
        write(self.tree / "scripts" / "test", "#!/bin/sh\nctest --output-on-failure\n", True)

    def tearDown(self):
        self.tmp.cleanup()

    def fake_setup(self, packages):
        path = self.dir / "setup"
        write(path, "#!/usr/bin/env bash\n"
                    f"packages=({' '.join(packages)})\n"
                    "[[ ${1:-} == --list ]] && printf '%s\\n' \"${packages[@]}\"\n", True)
        return path

    def check(self, packages):
        result = subprocess.run([str(CHECK), "--setup", str(self.fake_setup(packages)),
                                 "--source", str(self.tree), str(BUILD)],
                                capture_output=True, text=True, timeout=240)
        return result.returncode, result.stderr

    def test_the_real_list_covers_this_build_and_a_tree_that_runs_flatc(self):
        code, err = self.check(listed())
        self.assertEqual(code, 0, err)

    def test_a_list_without_a_header_package_fails_naming_it(self):
        self.assertIn("libglm-dev", listed())
        code, err = self.check([p for p in listed() if p != "libglm-dev"])
        self.assertEqual(code, 1, err)
        self.assertIn("libglm-dev: the build includes /usr/include/glm/", err)
        # Only that package is missing.
        self.assertEqual(len(err.strip().splitlines()), 1, err)

    def test_a_program_whose_package_is_not_listed_fails_naming_the_package(self):
        # (flatbuffers-compiler would not do: libflatbuffers-dev pulls it in.)
        write(self.tree / "CMakeLists.txt", "find_program(FLATC flatc REQUIRED)\n"
                                            "find_program(INBETWEEN_CCACHE ccache)\n")
        code, err = self.check([p for p in listed() if p != "ccache"])
        self.assertEqual(code, 1, err)
        self.assertIn("ccache: CMakeLists.txt: find_program(INBETWEEN_CCACHE ccache) runs "
                      "`ccache`", err)

    def test_a_script_that_runs_an_unlisted_program_fails_naming_its_package(self):
        # (socat: in the program table, its package not in scripts/setup's list.)
        write(self.tree / ".ci" / "run", "#!/bin/sh\nsocat TCP-LISTEN:4222 - &\n", True)
        # A comment that names a program does not count as running it.
        write(self.tree / "scripts" / "bench", "#!/bin/sh\n# later: under valgrind\n", True)
        code, err = self.check(listed())
        self.assertEqual(code, 1, err)
        self.assertIn("socat: .ci/run runs `socat`", err)
        self.assertNotIn("valgrind", err)

    def test_find_program_of_a_program_the_table_lacks_fails_naming_it(self):
        write(self.tree / "tests" / "CMakeLists.txt",
              "find_program(WIDGET_TOOL NAMES widget-tool PATHS /opt/widget)\n")
        code, err = self.check(listed())
        self.assertEqual(code, 1, err)
        self.assertIn("find_program(WIDGET_TOOL widget-tool): 'widget-tool' is not in", err)

    def test_python_import_of_an_unknown_module_fails_naming_it(self):
        write(self.tree / "tests" / "python" / "test_x.py",
              "import json\nimport flatbuffers\nimport yaml_of_some_kind\n")
        code, err = self.check(listed())
        self.assertEqual(code, 1, err)
        self.assertIn("imports 'yaml_of_some_kind'", err)
        self.assertNotIn("'json'", err)
        self.assertNotIn("'flatbuffers'", err)

    def test_no_build_records_is_an_error_not_a_pass(self):
        result = subprocess.run([str(CHECK), "--setup", str(SETUP), "--source", str(self.tree),
                                 str(self.dir / "no-build")], capture_output=True, text=True,
                                timeout=60)
        self.assertEqual(result.returncode, 2, result.stderr)
        self.assertIn("nothing to check", result.stderr)


class SetupTest(unittest.TestCase):
    """scripts/setup with a PATH of fakes: dpkg-query answers from $FAKE_INSTALLED, id from
    $FAKE_UID, and apt-get records its arguments instead of installing."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.bin = pathlib.Path(self.tmp.name) / "bin"
        self.log = pathlib.Path(self.tmp.name) / "apt.log"
        write(self.bin / "dpkg-query", """\
            #!/bin/bash
            for p in $FAKE_INSTALLED; do
              [[ $p == "${@: -1}" ]] && { printf 'install ok installed'; exit 0; }
            done
            exit 1
            """, True)
        write(self.bin / "id", "#!/bin/bash\necho \"$FAKE_UID\"\n", True)
        write(self.bin / "apt-get", f"#!/bin/bash\necho \"$*\" >> {self.log}\n", True)
        for tool in ("grep", "cat", "env"):
            (self.bin / tool).symlink_to(shutil.which(tool))

    def tearDown(self):
        self.tmp.cleanup()

    def setup(self, installed, uid):
        env = {"PATH": str(self.bin), "FAKE_INSTALLED": " ".join(installed),
               "FAKE_UID": str(uid)}
        return subprocess.run([shutil.which("bash"), str(SETUP)], env=env, capture_output=True,
                              text=True, timeout=60)

    def test_everything_present_does_nothing(self):
        result = self.setup(listed(), uid=1000)
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout + result.stderr, "")
        self.assertFalse(self.log.exists())

    def test_not_root_without_sudo_names_the_packages_in_one_line(self):
        missing = ["libhwy-dev", "ccache"]
        result = self.setup([p for p in listed() if p not in missing], uid=1000)
        self.assertNotEqual(result.returncode, 0)
        # In the list's order, one line, nothing tried.
        self.assertEqual(result.stderr, "scripts/setup: run as root: apt-get install "
                                        "ccache libhwy-dev\n")
        self.assertFalse(self.log.exists())

    def test_root_installs_only_what_is_missing(self):
        result = self.setup([p for p in listed() if p != "libhwy-dev"], uid=0)
        self.assertEqual(result.returncode, 0, result.stderr)
        calls = self.log.read_text().splitlines()
        self.assertEqual(calls[0], "update -qq")
        self.assertTrue(calls[1].endswith(" libhwy-dev"), calls)
        self.assertIn("install", calls[1])


if __name__ == "__main__":
    unittest.main()
