"""The campaign file: which program, cell and base scene, how many runs, a seed, and the
distributions of what varies from run to run.

A campaign file (``campaigns/*.yaml`` on the sample search path — the shipped
``samples/campaigns/``, the workspace, ``KILOBOT_SAMPLES`` — or any path; YAML or JSON) is
validated by :class:`Campaign`; every problem is reported with the field it is in
(``vary.parts.count.int: ...``). Field descriptions are the reference of
``docs/campaigns.md``. Units: metres, radians, seconds.
"""

from __future__ import annotations

import builtins
import hashlib
import json
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from planner.cell import CellError, format_validation_error, load_sample_file


class CampaignError(ValueError):
    """A campaign that cannot be used: a bad file, field, program or scene (names which)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Dist(_Strict):
    """A distribution of one varied value. Give a plain number for a fixed value, or a mapping
    with exactly one of `fixed`, `uniform`, `int`, `choice`."""

    fixed: float | None = Field(None, description="This value in every run.")
    uniform: tuple[float, float] | None = Field(None, description=(
        "`[low, high]`: uniform over the interval."))
    int: tuple[builtins.int, builtins.int] | None = Field(None, description=(
        "`[low, high]`: a uniform whole number, both ends included."))
    choice: list[float] | None = Field(None, min_length=1, description=(
        "One of these values (with `weights`, that often; else equally often)."))
    weights: list[float] | None = Field(None, description=(
        "Relative weights of the `choice` values (non-negative, not all 0)."))

    @model_validator(mode="before")
    @classmethod
    def _plain_number(cls, data: Any) -> Any:
        if isinstance(data, bool):
            raise ValueError("a distribution is a number or a mapping, not true/false")
        if isinstance(data, int | float):
            return {"fixed": data}
        return data

    @model_validator(mode="after")
    def _one_kind(self) -> Dist:
        given = [k for k in ("fixed", "uniform", "int", "choice") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of `fixed`, `uniform`, `int`, `choice` (got "
                             + (", ".join(given) or "none") + ")")
        if self.uniform is not None and not self.uniform[0] <= self.uniform[1]:
            raise ValueError(f"uniform: low {self.uniform[0]} is above high {self.uniform[1]}")
        if self.int is not None and not self.int[0] <= self.int[1]:
            raise ValueError(f"int: low {self.int[0]} is above high {self.int[1]}")
        if self.weights is not None:
            if self.choice is None:
                raise ValueError("weights: only with `choice`")
            if len(self.weights) != len(self.choice):
                raise ValueError(f"weights: {len(self.weights)} weights for "
                                 f"{len(self.choice)} choices")
            if any(w < 0 for w in self.weights) or sum(self.weights) <= 0:
                raise ValueError("weights: must be non-negative and not all 0")
        return self

    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value this distribution can give."""
        if self.fixed is not None:
            return self.fixed, self.fixed
        if self.uniform is not None:
            return self.uniform
        if self.int is not None:
            return float(self.int[0]), float(self.int[1])
        assert self.choice is not None
        return min(self.choice), max(self.choice)

    def varies(self) -> bool:
        """Whether two runs can get different values."""
        lo, hi = self.bounds()
        return hi > lo

    def draw(self, rng) -> float:
        """One value, drawn with the numpy generator ``rng`` (always one draw, so the values
        after it do not depend on which kind this is)."""
        u = float(rng.random())
        if self.fixed is not None:
            return self.fixed
        if self.uniform is not None:
            lo, hi = self.uniform
            return lo + u * (hi - lo)
        if self.int is not None:
            lo, hi = self.int
            return float(min(hi, lo + int(u * (hi - lo + 1))))
        assert self.choice is not None
        w = self.weights or [1.0] * len(self.choice)
        acc, total = 0.0, sum(w)
        for value, weight in zip(self.choice, w, strict=True):
            acc += weight / total
            if u < acc:
                return value
        return self.choice[-1]


def _check_range(d: Dist | None, lo: float, hi: float, what: str) -> None:
    if d is None:
        return
    a, b = d.bounds()
    if a < lo or b > hi:
        raise ValueError(f"{what} must stay within [{lo:g}, {hi:g}] (this one gives "
                         f"[{a:g}, {b:g}])")


def _ranged(ranges: dict[str, tuple[float, float]]):
    """A field validator keeping each named distribution within its range (the error is
    then reported at the field)."""

    def check(cls, v: Dist | None, info: ValidationInfo) -> Dist | None:
        lo, hi = ranges[str(info.field_name)]
        _check_range(v, lo, hi, "values")
        return v

    return field_validator(*ranges)(classmethod(check))


class PartsVariation(_Strict):
    """What varies in one spawn of the base scene: how many parts, of which types, where."""

    spawn: int = Field(0, ge=0, description="Index of the spawn of the base scene (`spawns.<i>`).")
    count: Dist | None = Field(None, description=(
        "Number of parts of a `bin` or `surface` spawn (whole numbers)."))
    mix: dict[str, float] | None = Field(None, description=(
        "Relative share of each object type among the parts (type name → weight, a type of "
        "the base scene); each part's type is drawn by these weights. Empty: the shares of "
        "the base scene's counts."))
    leaning: Dist | None = Field(None, description=(
        "Parts of a `bin` spawn leaning against a wall, grasp face turned to it (at most the "
        "number of parts)."))
    margin: Dist | None = Field(None, description=(
        "Clearance kept to the bin walls, metres: the spawn region is the bin floor less this "
        "margin all round, so a larger margin piles the parts denser in the middle."))
    layers: Dist | None = Field(None, description="Layers of a `pallet` spawn.")
    repeat: Dist | None = Field(None, description="Repetitions of a `conveyor` spawn's sequence.")

    _in_range = _ranged({"count": (0, 500), "leaning": (0, 500), "margin": (0, 1),
                         "layers": (1, 50), "repeat": (1, 1000)})

    @model_validator(mode="after")
    def _ranges(self) -> PartsVariation:
        if self.mix is not None:
            bad = [k for k, w in self.mix.items() if w < 0]
            if bad or (self.mix and sum(self.mix.values()) <= 0):
                raise ValueError("mix: weights must be non-negative and not all 0")
        return self


class FaultVariation(_Strict):
    """A simulated device fault whose probabilities vary (:class:`app.sim.scene.ServiceFault`)."""

    service: str = Field(..., min_length=1, description="Service id (`camera`, `robot`, a device).")
    method: str | None = Field(None, description="Only this method; empty: every method.")
    error_probability: Dist = Field(default_factory=lambda: Dist(fixed=0.0), description=(
        "Probability that a call is answered with an error."))
    timeout_probability: Dist = Field(default_factory=lambda: Dist(fixed=0.0), description=(
        "Probability that a call is never answered (the caller's timeout decides)."))

    _in_range = _ranged({"error_probability": (0, 1), "timeout_probability": (0, 1)})

    @model_validator(mode="after")
    def _ranges(self) -> FaultVariation:
        if self.error_probability.bounds()[1] + self.timeout_probability.bounds()[1] > 1:
            raise ValueError("error_probability + timeout_probability can exceed 1")
        return self


class Variation(_Strict):
    """Everything that varies from run to run. Each run also gets its own scene seed, so part
    poses (where each part lands), noise draws and faults differ in every run."""

    parts: list[PartsVariation] = Field(default_factory=list, description=(
        "Part counts, types and spawn regions, per spawn of the base scene."))
    pose_noise_position: Dist | None = Field(None, description=(
        "Perception pose noise: standard deviation of each position coordinate, metres."))
    pose_noise_angle: Dist | None = Field(None, description=(
        "Perception pose noise: standard deviation of the rotation error, radians."))
    miss_probability: Dist | None = Field(None, description=(
        "Probability that the camera misses an object it sees (per object and image)."))
    false_detection_rate: Dist | None = Field(None, description=(
        "Mean false detections per image (needs a `bin` spawn)."))
    slip_probability: Dist | None = Field(None, description=(
        "Probability that a gripped part is lost during the first motion after the grip "
        "(suction losing a part)."))
    robot_speed: Dist | None = Field(None, description=(
        "Speed override of the robot controller, in (0, 1]."))
    faults: list[FaultVariation] = Field(default_factory=list, description=(
        "Camera, robot and device faults: service errors and timeouts with a probability."))

    _in_range = _ranged({"pose_noise_position": (0, 1), "pose_noise_angle": (0, 3.2),
                         "miss_probability": (0, 1), "false_detection_rate": (0, 20),
                         "slip_probability": (0, 1), "robot_speed": (1e-3, 1)})

    @model_validator(mode="after")
    def _ranges(self) -> Variation:
        spawns = [p.spawn for p in self.parts]
        dup = sorted({s for s in spawns if spawns.count(s) > 1})
        if dup:
            raise ValueError(f"parts: spawn {dup[0]} is varied twice")
        return self


class RunOptions(_Strict):
    """How every run is run (as `kilobot run` options)."""

    time_scale: float = Field(0.0, ge=0, description=(
        "Wall seconds per simulated second (0: as fast as possible)."))
    preplan: bool = Field(False, description="Plan ahead while the robot moves.")
    max_steps: int | None = Field(20_000, ge=1, description=(
        "Fail a run after this many steps (a program that never ends)."))
    timeout_s: float = Field(600.0, gt=0, description=(
        "Wall seconds a run may take; one still going then is stopped and counts as failed "
        "(`E_CAMPAIGN_TIMEOUT`)."))


class Expectation(_Strict):
    """What the campaign is to show: the share of runs that must succeed."""

    success: Literal["finished", "all_placed"] = Field("all_placed", description=(
        "When a run counts as a success: `finished` (the program ended as finished) or "
        "`all_placed` (finished, and every part the scene spawned was placed)."))
    min_success_rate: float = Field(0.99, ge=0, le=1, description=(
        "The expectation holds when the lower end of the 95 % confidence interval of the "
        "success rate (Wilson) is at least this; the report also says whether the rate "
        "itself is."))
    statement: str = Field("", description="The expectation in words, printed in the report.")


class Campaign(_Strict):
    """A validation campaign: many runs of one program over randomised scenes."""

    name: str = Field(..., min_length=1, max_length=64, description="Campaign name.")
    description: str = Field("", description="What this campaign checks.")
    program: str = Field(..., min_length=1, description=(
        "Program: a name (`programs/<name>.json` on the sample search path) or a path "
        "(relative to the campaign file)."))
    cell: str | None = Field(None, description=(
        "The program's cell (optional: a check that the program names this cell)."))
    scene: str | None = Field(None, description=(
        "Base scene: a name on the search path or a path (relative to the campaign file); "
        "empty: the cell's default scene. The variation is applied to it."))
    runs: int = Field(100, ge=1, le=1_000_000, description="Number of runs.")
    seed: int = Field(0, ge=0, le=2**31 - 1, description=(
        "Campaign seed: run i's variation comes from (seed, i) alone."))
    run: RunOptions = Field(default_factory=RunOptions, description="How each run is run.")
    vary: Variation = Field(default_factory=Variation, description="What varies.")
    expect: Expectation = Field(default_factory=Expectation, description="What is expected.")
    source: str | None = Field(None, description="Set by the loader: the file it came from.")

    def digest(self) -> str:
        """A hash of what decides the runs (everything but `runs`, `description`, `source`):
        a results folder is resumed only by a campaign with the same digest."""
        data = self.model_dump(mode="json", exclude={"runs", "description", "source"})
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    def base_dir(self) -> Path:
        """The folder relative paths in the file are taken from."""
        return Path(self.source).parent if self.source else Path.cwd()


def load_campaign(name_or_path: str | Path, workspace: Path | None = None) -> Campaign:
    """Load and check a campaign file by name (``campaigns/<name>.yaml`` on the search path)
    or path. Raises :class:`CampaignError` naming the file and every bad field."""
    try:
        return load_sample_file(name_or_path, "campaigns", Campaign, workspace)
    except CellError as e:
        raise CampaignError(str(e)) from None


def campaign_from_data(data: Any, source: str = "campaign") -> Campaign:
    """A campaign from already-parsed data (an HTTP body); errors name ``source`` and fields."""
    if not isinstance(data, dict):
        raise CampaignError(f"{source}: a campaign must be a mapping at the top level")
    try:
        return Campaign.model_validate({**data, "source": None})
    except ValidationError as e:
        raise CampaignError(format_validation_error(e, source)) from None
