"""Allowed collision matrix: the link pairs of an arm that self-collision checks skip.

An SRDF lists them (``<disable_collisions link1= link2= reason=/>``). For a URDF
without one, :func:`collision_matrix` computes them the way MoveIt's setup
assistant does (``compute_default_collisions.cpp``), on the URDF's collision
meshes with pinocchio and coal:

1. **Adjacent** — links joined by a joint (parent and child), links on one rigid
   body (joined through fixed joints), and the neighbours of a link without
   collision geometry (they are joined through it).
2. **Default** — pairs in collision at the default configuration (each joint at
   0, or at the middle of its limits where 0 is outside them).
3. **Always** — pairs in collision in more than 95 % of random configurations
   (rounds of 200 samples, until a round finds no new pair).
4. **Never** — pairs apart in every one of ``samples`` random configurations
   (10,000, MoveIt's default). Stricter than MoveIt: a pair that comes within
   :data:`NEAR_MARGIN` of touching in some samples is also tried in
   configurations scattered around those (:data:`SEARCH_PER_SEED` around each of
   up to :data:`SEARCH_SEEDS`, normally distributed with :data:`SEARCH_STEP`
   standard deviation), and stays checked if it collides in any. A pair that collides only in rare configurations comes near
   far more often than it touches, so this finds what uniform samples miss; a pair
   that is always near but never touches (links one short link apart) stays
   disabled.

Every other pair stays checked. Random configurations are uniform within the joint
limits of the whole URDF (gripper joints included). Results are cached on disk in
:func:`cache_folder`, keyed by the URDF text, its collision mesh files and
:data:`ACM_VERSION`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

ACM_VERSION = "1"
"""Bumped whenever the computation changes: cached matrices of another version are ignored."""

SAMPLES = 10_000
"""Random configurations a pair must stay apart in to be disabled as ``Never``."""

NEAR_MARGIN = 0.02
"""Metres: a pair that comes this near in a sample is searched around (see the module doc)."""

SEARCH_SEEDS = 50
"""Near configurations kept per pair as seeds of the targeted search."""

SEARCH_PER_SEED = 40
"""Configurations tried around each seed."""

SEARCH_STEP = 0.1
"""Standard deviation (rad, or m for a prismatic joint) of the tried configurations."""

ALWAYS_FRACTION = 0.95
"""A pair colliding in more than this fraction of a round's samples is disabled as ``Always``."""

ALWAYS_ROUND = 200
"""Samples per round of the ``Always`` test."""

REASONS = ("Adjacent", "Default", "Always", "Never")
"""MoveIt's reasons for disabling a pair, in the order they are decided."""


class ComputedPairsWarning(UserWarning):
    """A robot's self-collision pairs were computed, not read from an SRDF."""


@dataclass(frozen=True)
class DisabledPair:
    """A link pair that self-collision checks skip, and why (one of :data:`REASONS`)."""

    link1: str
    link2: str
    reason: str


@dataclass(frozen=True)
class CollisionMatrix:
    """The disabled link pairs of a robot's collision model."""

    robot_name: str
    """The URDF's ``<robot name>``."""
    disabled: tuple[DisabledPair, ...]
    """Skipped pairs, by reason then name."""
    checked: tuple[tuple[str, str], ...]
    """Pairs of links with geometry that stay checked."""
    samples: int
    """Random configurations the ``Never`` pairs stayed apart in."""
    seconds: float
    """Time the computation took (the original one, for a cached matrix)."""
    cached: bool
    """Whether it was read from the cache."""

    def count(self, reason: str) -> int:
        """Number of pairs disabled for ``reason``."""
        return sum(p.reason == reason for p in self.disabled)

    def summary(self) -> str:
        """E.g. ``15 pairs checked; 13 disabled: 7 Adjacent, 0 Default, 0 Always, 6 Never``."""
        reasons = ", ".join(f"{self.count(r)} {r}" for r in REASONS)
        return f"{len(self.checked)} pairs checked; {len(self.disabled)} disabled: {reasons}"

    def srdf(self) -> str:
        """The matrix as an SRDF document (MoveIt's ``disable_collisions`` entries)."""
        return srdf_text(self.robot_name, self.disabled, self.samples)


def srdf_text(robot_name: str, pairs: Iterable[DisabledPair], samples: int = SAMPLES) -> str:
    """An SRDF document disabling ``pairs``, readable by pinocchio and MoveIt."""
    lines = [
        '<?xml version="1.0" ?>',
        f"<!-- Self-collision pairs computed from the URDF's collision meshes: Adjacent links, "
        f"pairs colliding by Default or Always, and pairs that Never collided in {samples} "
        f"random configurations (nor in a search around their near approaches). Review "
        f"them, then point the cell's robot.srdf at this file. -->",
        f"<robot name={quoteattr(robot_name)}>",
    ]
    for p in pairs:
        lines.append(f"    <disable_collisions link1={quoteattr(p.link1)} "
                     f"link2={quoteattr(p.link2)} reason={quoteattr(p.reason)}/>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def cache_folder() -> Path:
    """Folder of cached matrices: ``acm/`` beside the sphere-fit cache (``KILOBOT_CACHE``)."""
    from planner.spheres import cache_dir

    return cache_dir().parent / "acm"


# --------------------------------------------------------------------------- adjacency


def _urdf_joints(urdf_xml: str) -> tuple[str, list[str], list[tuple[str, str]]]:
    """Robot name, link names and (parent, child) link pairs of every joint."""
    root = ET.fromstring(urdf_xml)
    links = [e.get("name", "") for e in root.findall("link")]
    joints = []
    for j in root.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            joints.append((parent.get("link", ""), child.get("link", "")))
    return root.get("name", "robot"), links, joints


def adjacent_links(links: list[str], joints: list[tuple[str, str]],
                   with_geometry: set[str]) -> set[frozenset[str]]:
    """Link pairs joined by a joint, directly or through links without geometry (MoveIt's
    connection graph: a link without geometry joins all its neighbours to each other)."""
    graph: dict[str, set[str]] = {n: set() for n in links}
    for a, b in joints:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set()).add(a)
    for n in [n for n in graph if n not in with_geometry]:
        around = graph.pop(n)
        around.discard(n)
        for a in around:
            graph[a].discard(n)
            graph[a] |= around - {a}
    return {frozenset((a, b)) for a, around in graph.items() for b in around if a != b}


# --------------------------------------------------------------------------- sampling


def default_configuration(model: pin.Model) -> np.ndarray:
    """Each joint at 0, or at the middle of its limits where 0 is outside them (MoveIt's)."""
    lo, hi = _bounds(model)
    return np.where((lo <= 0) & (hi >= 0), 0.0, (lo + hi) / 2)


def _bounds(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    return np.where(np.isfinite(lo), lo, -math.pi), np.where(np.isfinite(hi), hi, math.pi)


class _PairChecker:
    """Collision tests of chosen link pairs (every geometry pair between them) on meshes.

    A pair "collides" when its meshes are nearer than ``margin`` (0: touching)."""

    def __init__(self, model: pin.Model, geom: pin.GeometryModel, pairs: list[tuple[str, str]],
                 margin: float = 0.0):
        self.model, self.data = model, model.createData()
        self.geom = geom.copy()
        self.geom.removeAllCollisionPairs()
        by_link: dict[str, list[int]] = {}
        for i, g in enumerate(geom.geometryObjects):
            by_link.setdefault(model.frames[g.parentFrame].name, []).append(i)
        self.owner: list[int] = []  # link pair index of each geometry pair
        self.of_pair: list[list[int]] = [[] for _ in pairs]  # geometry pairs of each link pair
        for k, (a, b) in enumerate(pairs):
            for i in by_link[a]:
                for j in by_link[b]:
                    self.of_pair[k].append(len(self.owner))
                    self.geom.addCollisionPair(pin.CollisionPair(min(i, j), max(i, j)))
                    self.owner.append(k)
        self.gdata = self.geom.createData()
        for r in self.gdata.collisionRequests:
            r.security_margin = margin
        self.n = len(pairs)

    def only(self, active: Iterable[int]) -> None:
        """Let :meth:`colliding` test only the link pairs ``active``."""
        keep = set(active)
        for k, owner in enumerate(self.owner):
            if owner in keep:
                self.gdata.activateCollisionPair(k)
            else:
                self.gdata.deactivateCollisionPair(k)

    def colliding(self, q: np.ndarray) -> set[int]:
        """The active link pairs in collision at ``q``."""
        if not pin.computeCollisions(self.model, self.data, self.geom, self.gdata, q, False):
            return set()
        active = self.gdata.activeCollisionPairs
        res = self.gdata.collisionResults
        return {self.owner[k] for k in range(len(self.owner))
                if active[k] and res[k].isCollision()}

    def touching(self, q: np.ndarray, pairs: Iterable[int]) -> set[int]:
        """Which of the link pairs ``pairs`` (active or not) collide at ``q``."""
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, q)
        return {k for k in pairs
                if any(pin.computeCollision(self.geom, self.gdata, g) for g in self.of_pair[k])}


def compute_collision_matrix(urdf_xml: str, model: pin.Model, geom: pin.GeometryModel,
                             samples: int = SAMPLES, seed: int = 0) -> CollisionMatrix:
    """Compute the disabled pairs of the robot ``model``/``geom`` (its collision geometry,
    as pinocchio built it from ``urdf_xml``) as the module docstring says."""
    t0 = time.perf_counter()
    name, links, joints = _urdf_joints(urdf_xml)
    joint_of: dict[str, int] = {}
    for g in geom.geometryObjects:
        joint_of.setdefault(model.frames[g.parentFrame].name, g.parentJoint)
    geo = [n for n in links if n in joint_of] + sorted(set(joint_of) - set(links))
    adjacent = adjacent_links(links, joints, set(geo))
    reason: dict[tuple[str, str], str] = {}
    candidates: list[tuple[str, str]] = []
    for i, a in enumerate(geo):
        for b in geo[i + 1:]:
            if frozenset((a, b)) in adjacent or joint_of[a] == joint_of[b]:
                reason[(a, b)] = "Adjacent"
            else:
                candidates.append((a, b))
    exact = _PairChecker(model, geom, candidates)
    rng = np.random.default_rng(seed)
    lo, hi = _bounds(model)
    open_ = set(range(exact.n))

    for k in exact.colliding(default_configuration(model)):
        reason[candidates[k]] = "Default"
        open_.discard(k)
    while open_:
        exact.only(open_)
        hits = np.zeros(exact.n, dtype=int)
        for q in rng.uniform(lo, hi, (ALWAYS_ROUND, model.nq)):
            for k in exact.colliding(q):
                hits[k] += 1
        always = {k for k in open_ if hits[k] > ALWAYS_FRACTION * ALWAYS_ROUND}
        if not always:
            break
        for k in always:
            reason[candidates[k]] = "Always"
        open_ -= always

    # Uniform samples. A pair that comes within NEAR_MARGIN keeps those configurations as
    # seeds of the targeted search below; once it has all its seeds it is only tested for
    # touching (the margin test costs more, the most for pairs that are always near).
    near = _PairChecker(model, geom, candidates, NEAR_MARGIN)
    never = set(open_)
    seeds: dict[int, list[np.ndarray]] = {}
    seeded: set[int] = set()
    near.only(never)
    exact.only(())
    for q in rng.uniform(lo, hi, (samples, model.nq)):
        close = near.colliding(q) if never - seeded else set()
        hit = exact.touching(q, close) if close else set()
        if seeded:
            hit |= exact.colliding(q)
        changed = bool(hit)
        for k in close - hit:
            seeds.setdefault(k, []).append(q)
            if len(seeds[k]) == SEARCH_SEEDS:
                seeded.add(k)
                changed = True
        if changed:
            never -= hit
            seeded &= never
            if not never:
                break
            near.only(never - seeded)
            exact.only(seeded)
    for k in sorted(never & seeds.keys()):
        Q = np.repeat(np.array(seeds[k]), SEARCH_PER_SEED, axis=0)
        Q = np.clip(Q + rng.normal(0.0, SEARCH_STEP, Q.shape), lo, hi)
        if any(exact.touching(q, (k,)) for q in Q):
            never.discard(k)
    for k in never:
        reason[candidates[k]] = "Never"

    order = {r: i for i, r in enumerate(REASONS)}
    disabled = tuple(sorted((DisabledPair(a, b, r) for (a, b), r in reason.items()),
                            key=lambda p: (order[p.reason], p.link1, p.link2)))
    checked = tuple(p for p in candidates if p not in reason)
    return CollisionMatrix(name, disabled, checked, samples, time.perf_counter() - t0, False)


# --------------------------------------------------------------------------- cache


def matrix_key(urdf_text: str, mesh_files: Iterable[Path], samples: int = SAMPLES,
               seed: int = 0) -> str:
    """Cache key of a robot's matrix: the URDF text, its collision meshes' bytes, the method."""
    h = hashlib.sha256(repr((ACM_VERSION, samples, seed, NEAR_MARGIN, SEARCH_SEEDS,
                             SEARCH_PER_SEED, SEARCH_STEP, ALWAYS_FRACTION,
                             ALWAYS_ROUND)).encode())
    h.update(urdf_text.encode())
    for f in sorted({str(Path(m)) for m in mesh_files}):
        h.update(f.rsplit("/", 1)[-1].encode())
        h.update(Path(f).read_bytes())
    return h.hexdigest()


def collision_matrix(urdf_text: str, urdf_xml: str, mesh_files: Iterable[Path],
                     model: pin.Model, geom: pin.GeometryModel, samples: int = SAMPLES,
                     seed: int = 0, cache: bool = True) -> CollisionMatrix:
    """:func:`compute_collision_matrix`, cached on disk per URDF (``urdf_text``, the file as
    written) and collision mesh files."""
    path = cache_folder() / f"{matrix_key(urdf_text, mesh_files, samples, seed)}.json"
    if cache and path.exists():
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
            return CollisionMatrix(
                d["robot"], tuple(DisabledPair(*p) for p in d["disabled"]),
                tuple((a, b) for a, b in d["checked"]), d["samples"], d["seconds"], True)
        except (OSError, ValueError, KeyError, TypeError):
            pass  # unreadable cache entry: recompute
    m = compute_collision_matrix(urdf_xml, model, geom, samples, seed)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({
            "robot": m.robot_name, "version": ACM_VERSION, "samples": m.samples,
            "seconds": round(m.seconds, 3),
            "disabled": [[p.link1, p.link2, p.reason] for p in m.disabled],
            "checked": [list(p) for p in m.checked],
        }, indent=1), encoding="utf-8")
        os.replace(tmp, path)
    return m
