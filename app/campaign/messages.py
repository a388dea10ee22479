"""What the HTTP API says about campaigns: requests, states and the WebSocket messages.

Each WebSocket message has a ``type`` literal, so the list :data:`CAMPAIGN_MESSAGES` is a
discriminated union a client can switch over. Every event carries ``seq`` (from 1, in
order, no repeats within a campaign): a client that reconnects with ``?since=<seq>``
gets what it missed.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class CampaignRequest(BaseModel):
    """Start a campaign: a campaign document, or the name of a campaign file of the server."""

    model_config = ConfigDict(extra="forbid")

    campaign: dict[str, Any] | None = Field(None, description=(
        "A campaign document (docs/campaigns.md); its `program` and `scene` must be names "
        "of the server's programs and scenes (no paths)."))
    campaign_name: str | None = Field(None, description=(
        "The name of a campaign file on the server (`campaigns/<name>.yaml`: shipped, "
        "workspace, KILOBOT_SAMPLES)."))
    runs: int | None = Field(None, ge=1, le=100_000, description=(
        "Number of runs (default: the campaign's)."))
    workers: int | None = Field(None, ge=1, le=1024, description=(
        "CPUs of the local Ray (default: the machine's; ignored when the server runs "
        "campaigns on a cluster, `KILOBOT_RAY_ADDRESS`)."))


class CampaignProgress(BaseModel):
    """Where a campaign is."""

    total: int = Field(..., description="Runs planned.")
    done: int = Field(0, description="Runs done (resumed ones included).")
    succeeded: int = Field(0, description="Runs that succeeded.")
    failed: int = Field(0, description="Runs that did not.")
    retried: int = Field(0, description="Runs run again after their worker was lost.")
    lost: int = Field(0, description="Runs whose worker was lost twice (status `lost`).")
    resumed: int = Field(0, description="Runs found done in the results folder.")
    eta_s: float | None = Field(None, description="Seconds to the end at the pace so far.")
    elapsed_s: float = Field(0.0, description="Seconds since this execution started.")


class CampaignInfo(BaseModel):
    """A campaign's public state."""

    campaign_id: str = Field(..., description="Id of the campaign on this server.")
    name: str = Field(..., description="Campaign name.")
    program: str = Field(..., description="Program the campaign runs.")
    cell: str = Field(..., description="The program's cell.")
    scene: str = Field(..., description="Base scene.")
    status: Literal["starting", "running", "finished", "stopped", "failed"] = Field(
        ..., description="`failed`: the campaign itself could not go on (see `error`).")
    progress: CampaignProgress = Field(..., description="Runs done so far.")
    events: int = Field(0, description="Events so far (the last `seq`).")
    error: str | None = Field(None, description="Why the campaign could not go on.")
    report: dict[str, Any] | None = Field(None, description=(
        "The report (docs/campaigns.md), once the campaign has ended."))


class CampaignList(BaseModel):
    """Campaigns this server knows, newest first."""

    campaigns: list[CampaignInfo]


class CampaignFile(BaseModel):
    """A campaign file the server has (shipped, or in the workspace's ``campaigns/``)."""

    name: str = Field(..., description="File name without its suffix; `campaign_name` names it.")
    source: str = Field(..., description="Where it was found (`samples`, `workspace`…).")
    program: str | None = Field(None, description="The program it runs (None: it does not load).")
    cell: str | None = Field(None, description="The program's cell.")
    description: str = Field("", description="What it is for.")
    runs: int | None = Field(None, description="How many runs it asks for.")
    error: str | None = Field(None, description="Why it cannot be used (it does not load).")


class CampaignRun(BaseModel):
    """One run of a campaign: its record and how to open it again."""

    record: dict[str, Any] = Field(..., description="The run's record (results file line).")
    scene: dict[str, Any] = Field(..., description="The run's concrete scene (a scene file).")
    scene_name: str | None = Field(None, description=(
        "For a failing run: the scene's name in the server's workspace (`POST /api/runs` "
        "with it and `seed` replays the run)."))
    replay_request: dict[str, Any] = Field(..., description=(
        "The body of `POST /api/runs` that replays this run (when `scene_name` is set)."))


class _Event(BaseModel):
    seq: int = Field(..., description="Sequence number within the campaign, from 1.")
    campaign_id: str = Field(..., description="The campaign.")


class CampaignStarted(_Event):
    """The campaign has started (or resumed)."""

    type: Literal["campaign_started"] = "campaign_started"
    name: str = Field(..., description="Campaign name.")
    runs: int = Field(..., description="Runs planned.")
    resumed: int = Field(0, description="Runs already done before this start.")
    digest: str = Field(..., description="The campaign's digest.")


class RunFinished(_Event):
    """One run is done (its record, in brief)."""

    type: Literal["run_finished"] = "run_finished"
    index: int = Field(..., description="Run index.")
    seed: int = Field(..., description="Scene seed of the run.")
    ok: bool = Field(..., description="Whether it counts as a success.")
    status: str = Field(..., description="`finished`, `failed`, `stopped` or `lost`.")
    error: dict[str, Any] | None = Field(None, description="code, routine, node, message.")
    attempt: int = Field(1, description="1, or 2 when run again after a lost worker.")
    retried: bool = Field(False, description="Run again after its worker was lost.")
    parts: int | None = Field(None, description="Parts the scene brought.")
    placed: int | None = Field(None, description="Parts placed (or carried away).")
    remaining: int | None = Field(None, description="Parts not placed.")
    cycle_s: float | None = Field(None, description="Simulated seconds per part placed.")
    planning_s: float | None = Field(None, description="Planner time of the run, seconds.")
    waiting_s: float | None = Field(None, description="Time the program waited for plans.")
    wall_s: float | None = Field(None, description="Wall time of the run, seconds.")
    values: dict[str, float] = Field(default_factory=dict, description="The varied values.")
    replay: str | None = Field(None, description="`kilobot run` command replaying a failure.")
    scene_file: str | None = Field(None, description="Where the failing run's scene was written.")
    scene_name: str | None = Field(None, description=(
        "A failing run's scene name in the server's workspace (open it in the IDE)."))


class CampaignProgressed(_Event, CampaignProgress):
    """Counters after a run."""

    type: Literal["campaign_progress"] = "campaign_progress"


class CampaignEnded(_Event):
    """The campaign has ended; the report is at `GET /api/campaigns/{id}`."""

    type: Literal["campaign_ended"] = "campaign_ended"
    status: str = Field(..., description="`finished`, `stopped` or `failed`.")
    headline: str | None = Field(None, description="The report's headline.")
    error: str | None = Field(None, description="Why it could not go on (`failed`).")


class CampaignStreamEnd(BaseModel):
    """Last message of a campaign's event stream."""

    type: Literal["stream_end"] = "stream_end"
    campaign_id: str = Field(..., description="The campaign.")
    status: str = Field(..., description="Final status.")


CAMPAIGN_MESSAGES: list[type[BaseModel]] = [CampaignStarted, RunFinished, CampaignProgressed, CampaignEnded,
                     CampaignStreamEnd]
"""Every message of ``WS /api/campaigns/{id}/events`` after the hello."""
