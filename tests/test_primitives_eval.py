"""``v2c-eval primitives`` end to end on one physical episode: the scene built from its seed, the
executor acting on what the head camera saw, the simulator's judgement, the table and the JSON."""

from __future__ import annotations

import json
from pathlib import Path

from v2c_executor.evaluate import main


def test_one_reach_episode_is_judged_tabled_and_written(tmp_path: Path) -> None:
    js, md = tmp_path / "episodes.json", tmp_path / "table.md"
    args = ["primitives", "--scenes", "1", "--seed", "3", "--verbs", "reach", "--hands", "righthand"]
    assert main([*args, "--json", str(js), "--markdown", str(md)]) == 0
    (ep,) = json.loads(js.read_text())
    assert (ep["verb"], ep["hand"], ep["seed"]) == ("reach", "righthand", 3)
    assert ep["commands"] == [f"righthand reach {ep['commands'][0].split()[-1]}"]
    assert ep["sim_time"] > 1.0 and ep["tilt_deg"] < 5.0 and ep["slip_m"] < 0.01
    if ep["result"] == "ok":  # judged by the simulator: the hand at a grasp frame of the object
        assert ep["success"] == (ep["judge"]["grasp_distance"] <= 0.03)
    else:
        assert not ep["success"] and ep["reason"]
    table = md.read_text()
    assert "seeds 3..3" in table and "in progress" not in table
    assert f"| reach | righthand | 1 | {int(ep['success'])} |" in table
    assert main(["primitives", "--verbs", "fly"]) == 2
