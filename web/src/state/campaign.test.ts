import { describe, expect, it } from "vitest";
import type { CampaignInfo, CampaignMessage } from "../generated/api";
import { campaignReducer, idleCampaign, type CampaignAction, type CampaignState } from "./campaign";

const apply = (s: CampaignState, ...actions: CampaignAction[]) => actions.reduce(campaignReducer, s);
let seq = 0;
const ev = (e: Record<string, unknown>) => ({ campaign_id: "c1", seq: ++seq, ...e }) as unknown as CampaignMessage;
const finished = (index: number, ok: boolean, error: Record<string, unknown> | null = null) =>
  ev({ type: "run_finished", index, seed: 100 + index, ok, status: ok ? "finished" : "failed", error, parts: 3, placed: ok ? 3 : 1, remaining: ok ? 0 : 2, scene_name: ok ? null : `cc1-run-${index}`, replay: null, values: {} });
const progress = (done: number, succeeded: number, total = 4) =>
  ev({ type: "campaign_progress", total, done, succeeded, failed: done - succeeded, retried: 0, lost: 0, resumed: 0, eta_s: 2, elapsed_s: 1 });
const grasp = { code: "E_ROBOT", routine: "pick_place", node: "grasp", message: "the robot did not execute" };

const info = (over: Partial<CampaignInfo>): CampaignInfo => ({
  campaign_id: "c1", name: "t", program: "bin_picking", cell: "ur5_bin", scene: "bin_parts", status: "running",
  progress: { total: 4, done: 0, succeeded: 0, failed: 0, retried: 0, lost: 0, resumed: 0, eta_s: null, elapsed_s: 0 }, events: 0, error: null, report: null, ...over,
});

describe("campaignReducer", () => {
  it("counts progress and groups failures by node and reason as runs arrive", () => {
    seq = 0;
    const s = apply(idleCampaign(), { type: "starting" }, { type: "started", info: info({}) }, {
      type: "events",
      events: [ev({ type: "campaign_started", name: "t", runs: 4, resumed: 0, digest: "d" }), finished(1, false, grasp), progress(1, 0), finished(0, true), progress(2, 1), finished(2, false, grasp), finished(3, false), progress(4, 1)],
    });
    expect(s.status).toBe("running");
    expect([s.done, s.total, s.succeeded, s.failed]).toEqual([4, 4, 1, 3]);
    expect(s.failures.map((f) => f.index)).toEqual([1, 2, 3]);
    expect(s.failures[0]).toMatchObject({ seed: 101, code: "E_ROBOT", routine: "pick_place", node: "grasp", sceneName: "cc1-run-1" });
    expect(s.groups).toEqual([
      { where: "pick_place/grasp", code: "E_ROBOT", count: 2, runs: [1, 2] },
      { where: "(end)", code: "E_PARTS_LEFT", count: 1, runs: [3] },
    ]);
  });

  it("skips events it has seen (a stream opened again replays from its last seq)", () => {
    seq = 0;
    const a = finished(0, false, grasp);
    const s = apply(idleCampaign(), { type: "started", info: info({}) }, { type: "events", events: [a] }, { type: "events", events: [a, finished(1, false, grasp)] });
    expect(s.failures.map((f) => f.index)).toEqual([0, 1]);
    expect(s.groups[0].count).toBe(2);
  });

  it("takes the report's figures and groups once the campaign has ended", () => {
    seq = 0;
    const report = { headline: "t: 1 of 4 runs succeeded", success: { rate: 0.25, ci95: [0.05, 0.7] }, failures: [{ node: "pick_place/grasp", code: "E_ROBOT", count: 3, runs: [1, 2, 3] }] };
    const s = apply(
      idleCampaign(),
      { type: "started", info: info({}) },
      { type: "events", events: [finished(1, false, grasp), ev({ type: "campaign_ended", status: "finished", headline: "t: 1 of 4 runs succeeded", error: null }), { type: "stream_end", campaign_id: "c1", status: "finished" }] },
      { type: "info", info: info({ status: "finished", report, progress: { ...info({}).progress, done: 4, succeeded: 1, failed: 3 } }) },
    );
    expect(s.status).toBe("finished");
    expect(s.streamEnded).toBe(true);
    expect(s.headline).toBe("t: 1 of 4 runs succeeded");
    expect(s.groups).toEqual([{ where: "pick_place/grasp", code: "E_ROBOT", count: 3, runs: [1, 2, 3] }]);
    expect([s.done, s.failed]).toEqual([4, 3]);
  });

  it("ignores what the server says of another campaign, and a refused start keeps its reason", () => {
    const s = apply(idleCampaign(), { type: "started", info: info({}) }, { type: "info", info: info({ campaign_id: "c2", status: "failed" }) });
    expect(s.status).toBe("running");
    const f = apply(idleCampaign(), { type: "starting" }, { type: "start_failed", message: "a campaign is going" });
    expect(f.status).toBe("idle");
    expect(f.error).toBe("a campaign is going");
  });
});
