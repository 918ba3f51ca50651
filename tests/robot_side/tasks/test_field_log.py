"""`mrmc task ... --record`: the field in a real .rrd, one frame per decision: believed and true
pose, obstacles, ball, the 15 free-space slots, the chosen action and who chose it."""

import json

import numpy as np

from robot_side.link.field_geometry import N_SLOTS
from robot_side.link.task_wire import MAX_FREE_DISTANCE_M
from robot_side.tasks.field_setups import OBSTACLE_CONFIGS
from robot_side.link.transport import loopback_endpoint
from tests.conftest import free_tcp_port
from tools.cli import main
from tools.logs.reader import read_chunks


def _rows(path, entity, column):
    chunks, _ = read_chunks(path, entities={entity})
    out = []
    for chunk, batch in chunks:
        if chunk.entity_path.lstrip("/") == entity and column in batch.schema.names:
            ticks = batch.column(batch.schema.get_field_index("decision")).to_pylist()
            values = batch.column(batch.schema.get_field_index(column)).to_pylist()
            out.extend(zip(ticks, values))
    return sorted(out, key=lambda r: r[0])


def _task(tmp_path, capsys, *args):
    rrd = tmp_path / "task.rrd"
    rc = main(["task", *args, "--mode", "auto", "--trials", "1", "--db-dir", str(tmp_path / "db"),
               "--listen", loopback_endpoint(free_tcp_port()), "--record", str(rrd), "--json"])
    assert rc == 0
    return rrd, json.loads(capsys.readouterr().out)


def test_obstacle_decisions_on_the_field(tmp_path, capsys):
    rrd, summary = _task(tmp_path, capsys, "obstacle", "--config", "a", "--uncertainty", "low")
    decisions = summary["results"][0]["decisions"]
    assert summary["rrd"] == str(rrd) and decisions >= 2
    texts = [t[0] for _, t in _rows(rrd, "field/decision", "TextLog:text")]
    assert len(texts) == decisions
    assert all("chosen by the model" in t for t in texts)
    # Truth and belief, one each per decision; under low uncertainty they differ, but little.
    true = _rows(rrd, "field/robot/true", "Arrows3D:origins")
    believed = _rows(rrd, "field/robot/believed", "Arrows3D:origins")
    assert len(true) == len(believed) == decisions
    gap = [np.linalg.norm(np.subtract(t[0], b[0])) for (_, t), (_, b) in zip(true, believed)]
    assert 0.0 < max(gap) < 0.5
    obstacles = _rows(rrd, "field/obstacles", "Boxes3D:centers")
    assert all(len(c) == len(OBSTACLE_CONFIGS["config_a"]) for _, c in obstacles)
    for _, strips in _rows(rrd, "field/free_space", "LineStrips3D:strips"):
        assert len(strips) == N_SLOTS
        lengths = [np.linalg.norm(np.subtract(s[1], s[0])) for s in strips]
        assert max(lengths) <= MAX_FREE_DISTANCE_M + 1e-6 and min(lengths) < MAX_FREE_DISTANCE_M  # obstacles seen
    # Each action arrow ends at the destination the trial reports.
    arrows = _rows(rrd, "field/action", "Arrows3D:vectors")
    origins = _rows(rrd, "field/action", "Arrows3D:origins")
    ends = [np.add(o[0], v[0])[:2] for (_, o), (_, v) in zip(origins, arrows)]
    np.testing.assert_allclose(ends, summary["results"][0]["destinations_xy_m"], atol=1e-3)


def test_dribble_decisions_show_the_ball_and_the_kick(tmp_path, capsys):
    rrd, summary = _task(tmp_path, capsys, "dribble", "--timeout-s", "60", "--uncertainty", "low")
    actions = summary["results"][0]["actions"]
    texts = [t[0] for _, t in _rows(rrd, "field/decision", "TextLog:text")]
    assert len(texts) == len(actions) >= 1
    for text, (code, _, source) in zip(texts, actions):
        assert ("shoot" if code == 0 else "dribble") in text and f"chosen by the {source}" in text
    assert len(_rows(rrd, "field/ball/true", "Points3D:positions")) == len(actions)
