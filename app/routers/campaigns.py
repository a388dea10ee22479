"""``/api/campaigns``: validation campaigns (docs/campaigns.md) as resources of the API.

``POST /api/campaigns`` starts one (a posted campaign document, or a campaign file of the
server by name), ``GET /api/campaigns/{id}`` gives its state and, once ended, its report,
``WS /api/campaigns/{id}/events?since=<seq>`` streams its events (every kept one with a
higher ``seq``, then live ones, then ``stream_end``), ``GET /api/campaigns/{id}/runs/{i}``
one run's record with its scene and the ``POST /api/runs`` body that replays it. The
campaigns themselves are kept by :class:`app.campaign.manager.CampaignManager`.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Annotated, Any

from fastapi import (
    APIRouter,
    Depends,
    HTTPException,
    Query,
    Request,
    WebSocket,
)
from fastapi.responses import HTMLResponse

from app.campaign.manager import CampaignManager, ManagedCampaign
from app.campaign.messages import (
    CampaignFile,
    CampaignInfo,
    CampaignList,
    CampaignRequest,
    CampaignRun,
    CampaignStreamEnd,
)
from app.routers.deps import plain_name
from app.routers.schemas import HelloMessage
from app.routers.streams import refuse_unknown, stream
from planner.cell import samples_dir

router = APIRouter(prefix="/api/campaigns", tags=["campaigns"])

PAGE = 1000
"""Events per page of ``GET /api/campaigns/{id}/events`` when no ``limit`` is given."""



def manager_of(app: Any) -> CampaignManager:
    """The app's campaign manager (made on first use, over the app's workspace)."""
    m = getattr(app.state, "campaigns", None)
    if m is None:
        m = app.state.campaigns = CampaignManager(app.state.store.root)
    return m


def _manager(request: Request) -> CampaignManager:
    return manager_of(request.app)


Campaigns = Annotated[CampaignManager, Depends(_manager)]
"""The campaign manager."""


def _get(campaigns: CampaignManager, campaign_id: str) -> ManagedCampaign:
    m = campaigns.get(campaign_id)
    if m is None:
        raise HTTPException(404, f"no campaign with id {campaign_id!r}")
    return m


@router.post("", response_model=CampaignInfo, status_code=201, summary="Start a campaign",
             responses={422: {"description": "the campaign, or what it names, is not usable"},
                        429: {"description": "a campaign is going already"}})
async def start_campaign(body: CampaignRequest, campaigns: Campaigns) -> CampaignInfo:
    """Check the campaign (errors name the field), then run it in the background."""
    from app.campaign.engine import prepare
    from app.campaign.spec import CampaignError, campaign_from_data, load_campaign

    if (body.campaign is None) == (body.campaign_name is None):
        raise HTTPException(422, "give exactly one of `campaign` (a document) and "
                                 "`campaign_name`")
    if campaigns.active() >= campaigns.max_campaigns:
        raise HTTPException(429, f"a campaign is going on this server (at most "
                                 f"{campaigns.max_campaigns} at once); wait for it to end or "
                                 "stop it", headers={"Retry-After": "5"})
    ws = campaigns.workspace
    try:
        if body.campaign_name is not None:
            campaign = await asyncio.to_thread(
                load_campaign, plain_name(body.campaign_name, "campaign"), ws)
        else:
            campaign = campaign_from_data(body.campaign, "campaign")
            # a posted document names the server's programs and scenes, never a path
            plain_name(campaign.program, "program")
            if campaign.scene is not None:
                plain_name(campaign.scene, "scene")
        plan = await asyncio.to_thread(prepare, campaign, ws)
    except CampaignError as e:
        raise HTTPException(422, str(e)) from None
    m = await campaigns.start(plan, body.runs, body.workers)
    return m.info()


@router.get("", response_model=CampaignList, summary="List campaigns")
def list_campaigns(campaigns: Campaigns) -> CampaignList:
    """Campaigns this server knows, newest first."""
    return CampaignList(campaigns=[m.info() for m in reversed(list(campaigns.campaigns.values()))])


@router.get("/files", response_model=list[CampaignFile], summary="List campaign files")
def campaign_files(campaigns: Campaigns) -> list[CampaignFile]:
    """The campaign files on the search path (shipped, the workspace's), each with the program
    it runs; one that does not load says why."""
    from app.campaign.spec import CampaignError, load_campaign
    from planner.cell import sample_files

    out = []
    for f in sample_files("campaigns", campaigns.workspace):
        info = CampaignFile(name=f.name, source=f.source)
        try:
            c = load_campaign(f.path)
        except CampaignError as e:
            info.error = str(e).replace(str(f.path), f.name)
        else:
            info.program, info.cell = c.program, c.cell
            info.description, info.runs = c.description, c.runs
        out.append(info)
    return out


@router.get("/files/{name}", summary="Get a campaign file",
            responses={404: {"description": "no campaign file of that name"}})
def campaign_file(name: str, campaigns: Campaigns) -> dict[str, Any]:
    """One campaign file, checked, as the document `POST /api/campaigns` takes."""
    from app.campaign.spec import CampaignError, load_campaign

    try:
        c = load_campaign(plain_name(name, "campaign"), campaigns.workspace)
    except CampaignError as e:
        raise HTTPException(404, str(e).replace(str(samples_dir()), "samples")) from None
    return c.model_dump(mode="json", exclude={"source"})


@router.get("/{campaign_id}", response_model=CampaignInfo, summary="Campaign state and report")
def get_campaign(campaign_id: str, campaigns: Campaigns) -> CampaignInfo:
    """State, progress and (once ended) the report of a campaign."""
    return _get(campaigns, campaign_id).info()


@router.get("/{campaign_id}/report.html", response_class=HTMLResponse,
            summary="Campaign report page")
def get_report_page(campaign_id: str, campaigns: Campaigns) -> HTMLResponse:
    """The report as a self-contained HTML page; 409 while the campaign is going."""
    from app.campaign.report import html_page

    m = _get(campaigns, campaign_id)
    if m.report is None:
        raise HTTPException(409, f"campaign {campaign_id} has no report yet (status {m.status})")
    return HTMLResponse(html_page(m.report))


@router.get("/{campaign_id}/runs/{index}", response_model=CampaignRun, summary="One run")
async def get_campaign_run(campaign_id: str, index: int, campaigns: Campaigns) -> CampaignRun:
    """A run's record, its concrete scene and the ``POST /api/runs`` body replaying it."""
    m = _get(campaigns, campaign_id)
    if not 0 <= index < m.total:
        raise HTTPException(404, f"campaign {campaign_id} has runs 0..{m.total - 1}, not {index}")
    got = await asyncio.to_thread(campaigns.run_of, m, index)
    if got is None:
        raise HTTPException(409, f"run {index} of campaign {campaign_id} is not done yet")
    return CampaignRun.model_validate(got)


@router.post("/{campaign_id}/stop", response_model=CampaignInfo, summary="Stop a campaign")
async def stop_campaign(campaign_id: str, campaigns: Campaigns) -> CampaignInfo:
    """Start no more runs; runs in flight are cancelled (a later start of the same campaign
    file does not resume a server campaign: each has its own folder)."""
    m = _get(campaigns, campaign_id)
    if m.ended.is_set():
        raise HTTPException(409, f"campaign {campaign_id} has already ended ({m.status})")
    m.stop.set()
    with contextlib.suppress(asyncio.TimeoutError):
        await asyncio.wait_for(m.ended.wait(), 30)
    return m.info()


@router.get("/{campaign_id}/events", summary="Events so far, a page at a time")
def get_campaign_events(
        campaign_id: str, campaigns: Campaigns,
        after: int = Query(0, ge=0, description="Events with `seq` above this."),
        limit: int = Query(PAGE, ge=1, le=10_000, description="Most events returned.")
) -> list[dict[str, Any]]:
    """The campaign's kept events with ``seq > after``, oldest first."""
    return _get(campaigns, campaign_id).log.page(after, limit)


@router.websocket("/{campaign_id}/events")
async def campaign_events(ws: WebSocket, campaign_id: str, since: int = 0) -> None:
    """Every kept event with ``seq > since``, then live ones, then ``stream_end``; for a
    campaign this server does not know, closed with code 4404 after the handshake."""
    campaigns = manager_of(ws.app)
    m = campaigns.get(campaign_id)
    if m is None:
        await refuse_unknown(ws, f"campaign: no campaign with id {campaign_id}")
        return
    await stream(ws, m, since, HelloMessage(stream="campaign").model_dump(),
                 lambda: CampaignStreamEnd(campaign_id=m.campaign_id,
                                           status=m.status).model_dump())
