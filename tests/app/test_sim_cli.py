"""`kilobot sim` as its own process: serves the services, stops on Ctrl-C, and a killed
server fails the client's pending calls with `disconnected`."""

import asyncio
import signal
import subprocess
import sys

import numpy as np
import pytest

from app.cli import main
from interpreter.rpc import ServiceClient, ServiceError
from planner.timing import time_parameterize


async def _start(*args):
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "app.cli", "sim", "--port", "0", *args,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    lines = []
    while True:
        line = (await asyncio.wait_for(proc.stdout.readline(), 60)).decode()
        if not line:
            raise AssertionError("kilobot sim ended early: " + "".join(lines)
                                 + (await proc.stderr.read()).decode())
        lines.append(line)
        if line.startswith("ws://"):
            return proc, line.strip(), lines


async def test_sim_serves_and_stops_on_ctrl_c():
    proc, url, lines = await _start("--cell", "ur5_bin", "--scene", "bin_parts", "--time-scale", "0")
    try:
        assert "services: camera, robot, vibrator" in "".join(lines)
        c = await ServiceClient.connect(url)
        cap = await c.call("camera", "capture", {}, 5)
        assert len(cap["objects"]) == 20
        await c.close()
    finally:
        proc.send_signal(signal.SIGINT)
        rc = await asyncio.wait_for(proc.wait(), 30)
    assert rc == 0
    assert "stopped" in (await proc.stdout.read()).decode()


async def test_server_killed_mid_call_fails_pending_calls_with_disconnected(ur5):
    proc, url, _ = await _start("--cell", "ur5_bin", "--time-scale", "1")
    try:
        c = await ServiceClient.connect(url)
        r = ur5
        q0 = np.array((await c.call("robot", "get_joints", {}, 5))["positions"])
        traj = time_parameterize(np.array([q0, q0 + 1.0]), r.vmax * 0.2, r.amax * 0.2,
                                 joint_names=list(r.joint_names)).to_wire()
        assert traj["points"][-1]["t"] > 1.5
        moving = asyncio.Event()  # the server's first progress notification: mid-trajectory
        pending = [
            asyncio.create_task(c.call("robot", "execute_trajectory", traj, 60,
                                       on_progress=lambda p: moving.set())),
            asyncio.create_task(c.call("vibrator", "start", {"seconds": 30}, 60)),
        ]
        await asyncio.wait_for(moving.wait(), 30)
        # the vibrator call is running too (answered by its end only): both are mid-call
        assert (await c.call("vibrator", "status", {}, 30))["running"] is True
        assert c.in_flight == 2
        proc.kill()
        done, not_done = await asyncio.wait(pending, timeout=30)
        assert not not_done
        for t in done:
            assert isinstance(t.exception(), ServiceError)
            assert t.exception().code == "disconnected"
        await c.close()
    finally:
        if proc.returncode is None:
            proc.kill()
        await proc.wait()


def test_sim_with_a_bad_cell_or_scene_fails_clearly(capsys):
    assert main(["sim", "--cell", "no_such_cell", "--port", "0"]) == 1
    assert "no_such_cell" in capsys.readouterr().err
    assert main(["sim", "--cell", "ur10_palletizing", "--scene", "bin_parts", "--port", "0"]) == 1
    assert "cell 'ur10_palletizing' has no bin 'bin'" in capsys.readouterr().err


@pytest.mark.parametrize("bad", [["--time-scale", "-1"]])
def test_sim_rejects_a_negative_time_scale(bad, capsys):
    assert main(["sim", "--port", "0", *bad]) == 2
    out, err = capsys.readouterr()
    assert "--time-scale must be >= 0" in err
    assert "ws://" not in out  # refused before serving anything


def test_sim_lists_the_shipped_scenes(capsys):
    assert main(["sim", "--list"]) == 0
    out = capsys.readouterr().out
    assert "bin_parts" in out and "ur10_depalletizing" in out
    # a scene lists every cell that has what it needs
    line = next(x for x in out.splitlines() if x.startswith("bin_parts "))
    assert "ur5_bin" in line and "ur5_dual_tool" in line and "panda_table" not in line
