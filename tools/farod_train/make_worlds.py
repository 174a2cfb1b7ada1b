#!/usr/bin/python3
"""Generates FAR-OD training worlds (hal/sim/worlds/README.md format), deterministically.

  /usr/bin/python3 tools/farod_train/make_worlds.py --out DIR [--count 10] [--seed 1]

The paper trained its feature net on 158 logs "from a wide variety of environments" and tested
on courses it had never seen. Course 1 and course 2 are the tests here, so these worlds hold the
same kinds of things (grass, dirt, gravel, trails; trees, tree rows, bushes, scrub, walls,
buildings, boxes) in other layouts, lighting and colours. World i depends only on (--seed, i):
adding worlds does not change the earlier ones. See README.md, "Training worlds".
"""
import argparse
import math
import os
import random
import sys

LENGTH = 110.0  # m from the start to the goal: more than a 75 s drive at 1.3 m/s


def fmt(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.3f}".rstrip("0").rstrip(".") if abs(v) >= 1e-3 else "0"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


class World:
    """One world: a centre line from the start towards the goal, things placed beside it."""

    def __init__(self, index, seed):
        # A string seed is hashed by Python's own algorithm (stable across runs and platforms,
        # unlike hash()), so world i is the same whatever --count is.
        self.r = random.Random(f"farod-world-{seed}-{index}")
        self.index, self.name = index, f"farod_train_{seed}_{index:02d}"
        self.ox, self.oy, self.sx, self.sy = -15.0, -45.0, LENGTH + 30.0, 90.0
        self.obstacles, self.surfaces, self.materials = [], [], {}
        self.line = self.centre_line()

    def u(self, a, b):
        return self.r.uniform(a, b)

    def on_terrain(self, p, margin=1.0):
        return (self.ox + margin <= p[0] <= self.ox + self.sx - margin
                and self.oy + margin <= p[1] <= self.oy + self.sy - margin)

    def centre_line(self):
        # A gentle random walk of the heading, pulled back towards +x, so that the goal stays
        # roughly ahead (fast mode heads for it) but the path bends like a real track.
        pts, x, y, h = [(0.0, 0.0)], 0.0, 0.0, 0.0
        while x < LENGTH:
            h = 0.6 * h + self.u(-0.35, 0.35)
            x, y = x + 5.0 * math.cos(h), max(-25.0, min(25.0, y + 5.0 * math.sin(h)))
            pts.append((round(x, 2), round(y, 2)))
        return pts

    def along(self, s):
        """Point and unit normal (left) at arc length s of the centre line."""
        for (x0, y0), (x1, y1) in zip(self.line, self.line[1:]):
            d = math.hypot(x1 - x0, y1 - y0)
            if s <= d:
                t = s / d
                return (x0 + t * (x1 - x0), y0 + t * (y1 - y0)), (-(y1 - y0) / d, (x1 - x0) / d)
            s -= d
        (x0, y0), (x1, y1) = self.line[-2], self.line[-1]
        d = math.hypot(x1 - x0, y1 - y0)
        return (x1, y1), (-(y1 - y0) / d, (x1 - x0) / d)

    def beside(self, s, lateral):
        (x, y), (nx, ny) = self.along(s)
        return (round(x + lateral * nx, 2), round(y + lateral * ny, 2))

    def clear_of_start(self, p, r=4.0):
        return math.hypot(p[0], p[1]) > r

    def side(self):
        return self.r.choice((-1.0, 1.0))

    def jitter_colour(self, base, amount):
        return [round(min(1.0, max(0.02, c * self.u(1 - amount, 1 + amount))), 3) for c in base]

    def make_materials(self):
        # Preset colours vary per world (another season, soil or light), and each world adds a
        # worn trail and a patch ground of its own, so the ground's appearance is not one set of
        # seven colours the courses also use.
        m = self.materials
        m["grass"] = {"albedo": self.jitter_colour([0.22, 0.42, 0.12], 0.3),
                      "contrast": round(self.u(0.3, 0.6), 2), "scale": round(self.u(0.15, 0.4), 2)}
        m["dirt"] = {"albedo": self.jitter_colour([0.42, 0.31, 0.20], 0.25),
                     "contrast": round(self.u(0.25, 0.45), 2)}
        m["gravel"] = {"albedo": self.jitter_colour([0.48, 0.45, 0.42], 0.2)}
        m["foliage"] = {"albedo": self.jitter_colour([0.12, 0.30, 0.08], 0.35),
                        "contrast": round(self.u(0.45, 0.7), 2)}
        m["bark"] = {"albedo": self.jitter_colour([0.30, 0.22, 0.15], 0.3)}
        m["trail"] = {"albedo": self.jitter_colour([0.34, 0.36, 0.17], 0.25),
                      "contrast": round(self.u(0.3, 0.5), 2), "scale": round(self.u(0.2, 0.5), 2)}
        # Dry grass, moss, sand, dark soil.
        m["patch"] = {"albedo": self.jitter_colour(self.r.choice(
            [[0.45, 0.40, 0.22], [0.30, 0.33, 0.12], [0.50, 0.46, 0.36], [0.28, 0.24, 0.18]]),
            0.15),
            "contrast": round(self.u(0.25, 0.55), 2), "scale": round(self.u(0.2, 0.8), 2)}
        m["masonry"] = {"albedo": self.jitter_colour(self.r.choice(
            [[0.55, 0.30, 0.22], [0.62, 0.58, 0.50], [0.40, 0.40, 0.42]]), 0.15),
            "contrast": round(self.u(0.15, 0.35), 2), "scale": round(self.u(0.3, 0.8), 2)}

    def make_surfaces(self):
        ground = self.r.choice(("dirt", "gravel", "trail", "dirt", "trail"))
        self.surfaces.append({"material": ground, "width": round(self.u(2.2, 3.6), 2),
                              "path": [list(p) for p in [(-4.0, 0.0)] + self.line]})
        # A second track branching off, and patches of other ground on both sides.
        s0 = self.u(20, 60)
        a, b = self.beside(s0, 0.0), self.beside(s0 + 25, self.side() * self.u(10, 25))
        if self.on_terrain(b):
            other = self.r.choice(("dirt", "gravel", "trail", "patch"))
            self.surfaces.append({"material": other, "width": round(self.u(1.8, 3.0), 2),
                                  "path": [list(a), list(b)]})
        for _ in range(self.r.randint(3, 7)):
            c = self.beside(self.u(5, LENGTH), self.side() * self.u(2, 20))
            if self.on_terrain(c):
                self.surfaces.append({"material": self.r.choice(("patch", "dirt", "gravel",
                                                                 "trail", "concrete")),
                                      "circle": list(c), "radius": round(self.u(1.5, 6), 2)})

    def add(self, entry, p):
        if self.on_terrain(p) and self.clear_of_start(p):
            self.obstacles.append(entry)

    def bush_keys(self, sparse):
        if sparse:  # see-through scrub: coarse leaves, low density (course 2's kind)
            return {"radius": round(self.u(0.5, 0.9), 2), "height": round(self.u(0.8, 1.6), 2),
                    "density": round(self.u(0.3, 0.42), 2), "leaf": round(self.u(0.14, 0.2), 2)}
        return {"radius": round(self.u(0.5, 1.1), 2), "height": round(self.u(0.7, 1.7), 2),
                "density": round(self.u(0.4, 0.6), 2), "leaf": round(self.u(0.06, 0.12), 2)}

    def tree_keys(self):
        h = self.u(5, 10)
        return {"trunk_radius": round(self.u(0.15, 0.35), 2), "height": round(h, 2),
                "crown_radius": round(self.u(1.6, 3.0), 2),
                "crown_height": round(h * self.u(0.35, 0.55), 2)}

    def make_obstacles(self):
        r = self.r
        # Tree rows along both sides, at their own distances and spacings.
        for sgn in (-1.0, 1.0):
            if r.random() < 0.8:
                lat = sgn * self.u(6, 14)
                path = [list(self.beside(s, lat + self.u(-1.5, 1.5))) for s in range(0, 111, 10)]
                path = [p for p in path if self.on_terrain(p)]
                if len(path) >= 2:
                    self.obstacles.append({"type": "tree_row", "path": path,
                                           "spacing": round(self.u(5, 12), 1),
                                           "jitter": round(self.u(0.3, 1.5), 2),
                                           **self.tree_keys()})
        # Scrub lines close to the track: the obstacles the robot sees at stereo range.
        for _ in range(r.randint(4, 8)):
            s, n, lat = self.u(8, LENGTH - 10), self.u(6, 20), self.side() * self.u(2.5, 6)
            path = [list(self.beside(s + k, lat + self.u(-0.8, 0.8))) for k in range(0, int(n), 3)]
            path = [p for p in path if self.on_terrain(p) and self.clear_of_start(p)]
            if len(path) >= 2:
                self.obstacles.append({"type": "scrub", "path": path,
                                       "spacing": round(self.u(0.9, 1.8), 2),
                                       "jitter": round(self.u(0.1, 0.4), 2),
                                       **self.bush_keys(r.random() < 0.4)})
        # Single bushes and trees, some close to the straight line to the goal (the robot must
        # steer round them, so it sees them from near and from the side).
        for _ in range(r.randint(8, 16)):
            p = self.beside(self.u(6, LENGTH), self.side() * self.u(0.0, 8.0))
            self.add({"type": "bush", "at": list(p), **self.bush_keys(r.random() < 0.3)}, p)
        for _ in range(r.randint(4, 10)):
            p = self.beside(self.u(8, LENGTH), self.side() * self.u(2.5, 12.0))
            self.add({"type": "tree", "at": list(p), **self.tree_keys()}, p)
        # Walls and buildings beside the track, boxes near it.
        for _ in range(r.randint(0, 2)):
            s, lat = self.u(15, LENGTH - 15), self.side() * self.u(4, 10)
            a, b = self.beside(s, lat), self.beside(s + self.u(6, 16), lat + self.u(-2, 2))
            if self.on_terrain(a) and self.on_terrain(b) and self.clear_of_start(a):
                self.obstacles.append({"type": "wall", "path": [list(a), list(b)],
                                       "height": round(self.u(0.9, 2.5), 2),
                                       "thickness": round(self.u(0.2, 0.5), 2),
                                       "material": r.choice(("concrete", "masonry", "wood"))})
        if r.random() < 0.5:
            p = self.beside(self.u(20, LENGTH - 10), self.side() * self.u(12, 20))
            self.add({"type": "building", "at": list(p),
                      "size": [round(self.u(6, 18), 1), round(self.u(6, 12), 1),
                               round(self.u(3, 8), 1)],
                      "yaw_deg": round(self.u(0, 90), 1),
                      "material": r.choice(("concrete", "masonry"))}, p)
        for _ in range(r.randint(0, 4)):
            p = self.beside(self.u(10, LENGTH), self.side() * self.u(1.5, 6))
            self.add({"type": "box", "at": list(p),
                      "size": [round(self.u(0.4, 1.5), 2), round(self.u(0.4, 1.5), 2),
                               round(self.u(0.4, 1.2), 2)],
                      "yaw_deg": round(self.u(0, 90), 1),
                      "material": r.choice(("wood", "concrete", "masonry", "bark"))}, p)

    def lighting(self):
        return {"sun_azimuth_deg": round(self.u(0, 360), 1),
                "sun_elevation_deg": round(self.u(15, 75), 1),
                "sun": round(self.u(0.5, 1.0), 2), "ambient": round(self.u(0.22, 0.5), 2),
                "sky_horizon": self.jitter_colour([0.75, 0.8, 0.85], 0.1),
                "sky_zenith": self.jitter_colour([0.35, 0.5, 0.8], 0.15),
                "exposure": round(self.u(0.8, 1.25), 2)}

    def terrain(self):
        hills = []
        for _ in range(self.r.randint(2, 5)):
            # <= 1 m: ground above the 1 m camera makes the renderer march long rays.
            hills.append({"at": [round(self.u(0, LENGTH), 1), round(self.u(-30, 30), 1)],
                          "radius": round(self.u(6, 14), 1), "height": round(self.u(-0.5, 1.0), 2)})
        return hills

    def text(self, seed):
        self.make_materials()
        self.make_surfaces()
        self.make_obstacles()
        goal = self.line[-1]
        lines = [f"# FAR-OD training world {self.index} of seed {seed}, written by "
                 "tools/farod_train/make_worlds.py: do not edit (regenerate).",
                 f"name: {self.name}", f"seed: {self.r.randint(1, 100000)}", "terrain:",
                 f"  origin: {fmt([self.ox, self.oy])}", f"  size: {fmt([self.sx, self.sy])}",
                 "  resolution: 0.5", "  hills:"]
        lines += [f"    - {fmt(h)}" for h in self.terrain()]
        rough = {"amplitude": round(self.u(0.03, 0.08), 3), "wavelength": round(self.u(3, 6), 1)}
        lines += [f"  roughness: {fmt(rough)}",
                  f"  material: {self.r.choice(('grass', 'grass', 'grass', 'patch'))}",
                  "materials:"]
        lines += [f"  {k}: {fmt(v)}" for k, v in self.materials.items()]
        lines.append("surfaces:")
        lines += [f"  - {fmt(s)}" for s in self.surfaces]
        lines.append("obstacles:")
        lines += [f"  - {fmt(o)}" for o in self.obstacles]
        lines += ["regions:", "  start: {pose: [0, 0, 0]}",
                  f"  goal: {{at: {fmt(list(goal))}, radius: 3}}",
                  f"lighting: {fmt(self.lighting())}",
                  f"route: {fmt([list(p) for p in self.line])}", ""]
        return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(prog="make_worlds", description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="directory for the world files")
    p.add_argument("--count", type=int, default=10, help="number of worlds (10)")
    p.add_argument("--seed", type=int, default=1, help="seed of the whole set (1)")
    a = p.parse_args(argv)
    if a.count < 1:
        p.error("--count must be >= 1")
    os.makedirs(a.out, exist_ok=True)
    for i in range(a.count):
        w = World(i, a.seed)
        path = os.path.join(a.out, w.name + ".yaml")
        with open(path + ".tmp", "w") as f:
            f.write(w.text(a.seed))
        os.replace(path + ".tmp", path)
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
