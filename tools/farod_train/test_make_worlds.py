#!/usr/bin/python3
"""Tests of make_worlds.py (numpy and torch not needed).

  /usr/bin/python3 tools/farod_train/test_make_worlds.py       exit 0 pass, 1 fail, 77 skip

With NEARFARD=path/to/nearfard in the environment, every generated world is also loaded by the
firmware's strict world loader (a 0.2 s drive); without it that test skips, visibly.
"""
import contextlib
import io
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True

import make_worlds  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(HERE))


TMP = tempfile.mkdtemp(prefix="farod_worlds_test_")


def tearDownModule():
    shutil.rmtree(TMP, ignore_errors=True)


def generate(count, seed):
    d = tempfile.mkdtemp(dir=TMP)
    with contextlib.redirect_stdout(io.StringIO()):
        make_worlds.main(["--out", d, "--count", str(count), "--seed", str(seed)])
    texts = {}
    for f in sorted(os.listdir(d)):
        with open(os.path.join(d, f)) as fh:
            texts[f] = fh.read()
    return d, texts


def points(text, key):
    """Every [x, y] pair after `key:` in the flow-style file."""
    out = []
    for m in re.finditer(key + r": (\[\[.*?\]\]|\[[-0-9.]+, [-0-9.]+\])", text):
        out += [(float(a), float(b)) for a, b in re.findall(r"\[(-?[0-9.]+), (-?[0-9.]+)\]",
                                                           m.group(1))]
    return out


class MakeWorlds(unittest.TestCase):
    def test_same_seed_same_worlds_and_world_i_does_not_depend_on_count(self):
        _, a = generate(3, 5)
        _, b = generate(3, 5)
        _, c = generate(5, 5)
        self.assertEqual(a, b)
        for name, text in a.items():
            self.assertEqual(c[name], text)

    def test_worlds_differ_between_indices_and_seeds(self):
        _, a = generate(4, 1)
        _, b = generate(4, 2)
        bodies = [t.split("\n", 2)[2] for t in list(a.values()) + list(b.values())]
        self.assertEqual(len(set(bodies)), len(bodies))
        # What varies: layout (obstacle positions), lighting and colours.
        for key in ("sun_azimuth_deg", "albedo", "at"):
            values = [re.findall(key + r": ([^,}]+)", t)[0] for t in a.values()]
            self.assertEqual(len(set(values)), len(values), key)

    def test_the_courses_kinds_are_there_and_everything_is_on_the_terrain(self):
        _, worlds = generate(6, 3)
        kinds = set()
        for name, text in worlds.items():
            self.assertNotIn("course", name)
            kinds |= set(re.findall(r"type: (\w+)", text))
            ox, oy = map(float, re.search(r"origin: \[(-?[0-9.]+), (-?[0-9.]+)\]", text).groups())
            sx, sy = map(float, re.search(r"size: \[([0-9.]+), ([0-9.]+)\]", text).groups())
            # Every point of the route, the goal and every obstacle (the loader's rule);
            # surfaces and hills may extend beyond the terrain.
            pts = points(text, "route") + points(text, "goal: {at")
            for line in text.splitlines():
                if line.startswith("  - {type:"):
                    pts += [(float(a), float(b))
                            for a, b in re.findall(r"\[(-?[0-9.]+), (-?[0-9.]+)\]", line)]
            self.assertGreater(len(pts), 50)
            for x, y in pts:
                self.assertTrue(ox <= x <= ox + sx and oy <= y <= oy + sy, (name, x, y))
        self.assertTrue({"tree", "tree_row", "bush", "scrub", "wall"} <= kinds, kinds)

    @unittest.skipUnless(os.environ.get("NEARFARD"), "NEARFARD=path/to/nearfard not set")
    def test_the_firmware_loads_every_world(self):
        d, worlds = generate(4, 1)
        config = os.environ.get("NEARFAR_CONFIG",
                                os.path.join(ROOT, "firmware/config/nearfar.yaml"))
        for name in worlds:
            r = subprocess.run([os.environ["NEARFARD"], "--config", config, "--hal", "sim",
                                "--world", os.path.join(d, name), "--mode", "fast",
                                "--max-time", "0.2"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)


if __name__ == "__main__":
    r = unittest.main(exit=False, verbosity=2).result
    sys.exit(1 if not r.wasSuccessful() else 77 if r.skipped else 0)
