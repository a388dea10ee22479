// A replay of a recorded run: the record (of a run of the server, or a file opened here), the
// moment shown, play/pause; the run as it was then (state/replay.ts) for the canvas, variables
// and timeline, and the same moment sent to the 3D view (one request at a time, the latest wins).
import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import { api, ApiError } from "../api";
import { frameAt, loadRecord, prepareReplay, stateAt, type Replay } from "../state/replay";
import type { RunState } from "../state/run";

export interface ReplayControls {
  replay: Replay | null;
  /** Where the replay came from: `run <id>` or the file's name. */
  source: string | null;
  /** The moment shown, seconds since the run started. */
  t: number;
  playing: boolean;
  /** The run as it was at `t` (null: no replay). */
  state: RunState | null;
  /** Why the 3D view does not follow the replay (null: it does, or there is no replay). */
  viewProblem: string | null;
  seek: (t: number) => void;
  play: () => void;
  pause: () => void;
  openRun: (id: string) => Promise<void>;
  openFile: (f: File) => Promise<void>;
  close: () => void;
}

export function useReplay(opts: { view3d: boolean; onError: (text: string) => void }): ReplayControls {
  const [replay, setReplay] = useState<Replay | null>(null);
  const [source, setSource] = useState<string | null>(null);
  const [t, setT] = useState(0);
  const [playing, setPlaying] = useState(false);
  const [viewProblem, setViewProblem] = useState<string | null>(null);
  const tRef = useRef(t);
  tRef.current = t;
  const onError = useRef(opts.onError);
  onError.current = opts.onError;

  const show = useCallback((rp: Replay, from: string) => {
    setReplay(rp);
    setSource(from);
    setPlaying(false);
    setViewProblem(null);
    // Opened at its end: the run as it ended; the slider goes back from there.
    setT(rp.duration);
  }, []);

  const openRun = useCallback(
    async (id: string) => {
      try {
        show(prepareReplay(loadRecord(await api.record(id), `the record of run ${id}`)), `run ${id}`);
      } catch (e) {
        onError.current(`cannot replay run ${id}: ${(e as Error).message}`);
      }
    },
    [show],
  );
  const openFile = useCallback(
    async (f: File) => {
      try {
        let raw: unknown;
        try {
          raw = JSON.parse(await f.text());
        } catch (e) {
          throw new Error(`${f.name} is not JSON: ${(e as Error).message}`);
        }
        show(prepareReplay(loadRecord(raw, f.name)), f.name);
      } catch (e) {
        onError.current(`cannot replay ${f.name}: ${(e as Error).message}`);
      }
    },
    [show],
  );
  const close = useCallback(() => {
    setReplay(null);
    setSource(null);
    setPlaying(false);
  }, []);
  const seek = useCallback(
    (to: number) => {
      setPlaying(false);
      setT(Math.min(Math.max(0, to), replay?.duration ?? 0));
    },
    [replay],
  );

  // Play: the recorded time goes by as it did (from the start when at the end).
  useEffect(() => {
    if (!playing || !replay) return;
    let frame = 0;
    let last = performance.now();
    const tick = (now: number) => {
      const next = tRef.current + (now - last) / 1000;
      last = now;
      if (next >= replay.duration) {
        setT(replay.duration);
        setPlaying(false);
        return;
      }
      tRef.current = next;
      setT(next);
      frame = requestAnimationFrame(tick);
    };
    frame = requestAnimationFrame(tick);
    return () => cancelAnimationFrame(frame);
  }, [playing, replay]);
  const play = useCallback(() => {
    if (!replay) return;
    setT((cur) => (cur >= replay.duration ? 0 : cur));
    setPlaying(true);
  }, [replay]);
  const pause = useCallback(() => setPlaying(false), []);

  const state = useMemo(() => (replay ? stateAt(replay, t) : null), [replay, t]);

  // The 3D view shows the same moment: one request at a time, then the newest moment asked for.
  const busy = useRef(false);
  const wanted = useRef<(() => Promise<unknown>) | null>(null);
  const refused = useRef(false);
  useEffect(() => {
    refused.current = false;
  }, [replay]);
  useEffect(() => {
    if (!replay || !state || !opts.view3d || refused.current || !replay.record.cell) return;
    const frame = frameAt(replay, t, state);
    wanted.current = () => api.replayFrame(frame);
    const pump = () => {
      const next = wanted.current;
      if (busy.current || !next) return;
      wanted.current = null;
      busy.current = true;
      next()
        .then(() => setViewProblem(null))
        .catch((e: ApiError) => {
          if (e.status === 503 || e.status === 422) refused.current = true;
          setViewProblem(`the 3D view does not follow the replay: ${e.message}`);
        })
        .finally(() => {
          busy.current = false;
          if (!refused.current) pump();
        });
    };
    pump();
  }, [replay, state, t, opts.view3d]);

  return { replay, source, t, playing, state, viewProblem, seek, play, pause, openRun, openFile, close };
}
