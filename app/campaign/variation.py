"""One run's concrete scene, made from the base scene, the campaign's variation and
``(campaign seed, run index)`` alone.

The values are drawn from one numpy generator seeded ``[seed, index]`` in a fixed order
(the order of :class:`app.campaign.spec.Variation`'s fields), each distribution taking
exactly one draw, so a run's values never depend on other runs or on the machine. The
scene's own ``seed`` (part poses, noise, slips, faults) is drawn first. The concrete scene
is an ordinary scene file: ``kilobot run PROGRAM --scene <file> --seed <seed>`` replays
the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.campaign.spec import Campaign, CampaignError, PartsVariation
from app.sim.scene import BinSpawn, ConveyorSpawn, Count, PalletSpawn, Scene, SurfaceSpawn


@dataclass
class RunVariation:
    """The concrete variation of one run."""

    index: int
    seed: int
    """The scene seed (`kilobot run --seed`)."""
    scene: Scene
    values: dict[str, float]
    """Every varied value by name (``parts``, ``parts.peg``, ``pose_noise_position``...)."""


def check_variation(campaign: Campaign, base: Scene) -> None:
    """Raise :class:`CampaignError` naming the field when the variation does not fit the
    base scene (a spawn index it lacks, a type it does not have, a knob of another kind)."""
    problems = []
    for i, p in enumerate(campaign.vary.parts):
        where = f"vary.parts.{i}"
        if p.spawn >= len(base.spawns):
            problems.append(f"{where}.spawn: the base scene {base.name!r} has "
                            f"{len(base.spawns)} spawn(s); there is no spawn {p.spawn}")
            continue
        s = base.spawns[p.spawn]
        allowed = {"bin": {"count", "mix", "leaning", "margin"}, "surface": {"count", "mix"},
                   "pallet": {"layers"}, "conveyor": {"repeat"}}[s.kind]
        for knob in ("count", "mix", "leaning", "margin", "layers", "repeat"):
            if getattr(p, knob) is not None and knob not in allowed:
                problems.append(f"{where}.{knob}: spawn {p.spawn} of {base.name!r} is a "
                                f"`{s.kind}` spawn, which has no {knob} (it has: "
                                f"{', '.join(sorted(allowed))})")
        names = {t.name for t in base.object_types}
        for t in (p.mix or {}):
            if t not in names:
                problems.append(f"{where}.mix.{t}: the base scene has no object type {t!r} "
                                f"(types: {', '.join(sorted(names))})")
    v = campaign.vary
    if v.false_detection_rate is not None and v.false_detection_rate.bounds()[1] > 0 and \
            not any(isinstance(s, BinSpawn) for s in base.spawns):
        problems.append("vary.false_detection_rate: false detections lie in a bin; the base "
                        f"scene {base.name!r} has no `bin` spawn")
    if problems:
        raise CampaignError("\n".join(f"{campaign.source or campaign.name}: {p}"
                                      for p in problems))


def _counts(p: PartsVariation, spawn: BinSpawn | SurfaceSpawn, rng, values: dict) -> list[Count]:
    base = {c.type: c.count for c in spawn.objects}
    order = list(base)
    total = int(p.count.draw(rng)) if p.count is not None else sum(base.values())
    mix = p.mix if p.mix else {t: float(n) for t, n in base.items()}
    types = [t for t in mix if mix[t] > 0]
    if not types:  # a base spawn of zero parts and no mix: keep its types
        types, mix = order, {t: 1.0 for t in order}
    order += [t for t in types if t not in order]
    w = np.array([mix[t] for t in types], dtype=float)
    drawn = rng.multinomial(total, w / w.sum()) if total > 0 else np.zeros(len(types), int)
    counts = {t: 0 for t in order}
    counts.update({t: int(n) for t, n in zip(types, drawn, strict=True)})
    values[f"parts.{p.spawn}"] = float(total)
    for t in order:
        values[f"parts.{p.spawn}.{t}"] = float(counts[t])
    kept = [Count(type=t, count=counts[t]) for t in order if counts[t] > 0]
    return kept or [Count(type=order[0], count=0)]


def derive(campaign: Campaign, base: Scene, index: int) -> RunVariation:
    """Run ``index``'s concrete scene (named ``<campaign>-run-<index>``) and its values."""
    if index < 0:
        raise ValueError("index must be >= 0")
    rng = np.random.default_rng([campaign.seed, index])
    seed = int(rng.integers(0, 2**31 - 1))
    v = campaign.vary
    values: dict[str, float] = {}
    data: dict[str, Any] = base.model_dump(mode="json", exclude={"source"})
    spawns = list(base.spawns)
    for p in v.parts:
        s = spawns[p.spawn]
        upd: dict[str, Any] = {}
        if isinstance(s, BinSpawn | SurfaceSpawn) and (p.count is not None or p.mix):
            upd["objects"] = _counts(p, s, rng, values)
        if isinstance(s, BinSpawn):
            n = sum(c.count for c in upd.get("objects", s.objects))
            if p.leaning is not None:
                upd["leaning"] = min(n, int(p.leaning.draw(rng)))
                values[f"leaning.{p.spawn}"] = float(upd["leaning"])
            elif s.leaning > n:
                upd["leaning"] = n
            if p.margin is not None:
                upd["margin"] = p.margin.draw(rng)
                values[f"margin.{p.spawn}"] = upd["margin"]
        if isinstance(s, PalletSpawn) and p.layers is not None:
            upd["layers"] = int(p.layers.draw(rng))
            values[f"layers.{p.spawn}"] = float(upd["layers"])
        if isinstance(s, ConveyorSpawn) and p.repeat is not None:
            upd["repeat"] = int(p.repeat.draw(rng))
            values[f"repeat.{p.spawn}"] = float(upd["repeat"])
        spawns[p.spawn] = s.model_copy(update=upd)
    data["spawns"] = [s.model_dump(mode="json") for s in spawns]
    noise = dict(data.get("pose_noise") or {})
    for key, field in (("pose_noise_position", "position"), ("pose_noise_angle", "angle")):
        d = getattr(v, key)
        if d is not None:
            noise[field] = values[key] = d.draw(rng)
    data["pose_noise"] = noise
    for key in ("miss_probability", "false_detection_rate", "slip_probability", "robot_speed"):
        d = getattr(v, key)
        if d is not None:
            data[key] = values[key] = d.draw(rng)
    faults = list(data.get("faults") or [])
    for f in v.faults:
        e, t = f.error_probability.draw(rng), f.timeout_probability.draw(rng)
        label = f.service + (f".{f.method}" if f.method else "")
        values[f"fault.{label}.error"], values[f"fault.{label}.timeout"] = e, t
        faults.append({"service": f.service, "method": f.method, "error_probability": e,
                       "timeout_probability": t})
    data["faults"] = faults
    data["seed"] = seed
    data["name"] = f"{campaign.name}-run-{index}"
    data["description"] = (f"Run {index} of campaign {campaign.name!r} (seed {campaign.seed}), "
                           f"made from scene {base.name!r}.")
    try:
        scene = Scene.model_validate(data)
    except ValueError as e:
        raise CampaignError(f"run {index}: the varied scene is not valid: {e}") from None
    return RunVariation(index=index, seed=seed, scene=scene, values=values)


def scene_document(scene: Scene) -> dict[str, Any]:
    """The scene as the data of a scene file (what ``load_scene`` reads back)."""
    return scene.model_dump(mode="json", exclude={"source"})
