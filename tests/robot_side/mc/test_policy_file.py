"""Policy files: save/load round trip with provenance; bad files give clear errors."""

import json

import numpy as np
import pytest

from robot_side.mc import (
    LinearCoupling,
    LocallyWeightedRegression,
    MostSimilarState,
    NormalFitPerBin,
    PolicyFileError,
    load_policy,
    read_policy_meta,
    save_policy,
)


def _policies():
    rng = np.random.default_rng(3)
    s = np.column_stack([rng.integers(0, 5, 300), rng.normal(0, 5, (300, 2)).round()])
    c = rng.normal(0, 0.1, (300, 2))
    return [
        NormalFitPerBin.fit(s[:, 1:], c, state_names=["ax", "ay"], action_names=["r", "p"]),
        LocallyWeightedRegression.fit(s, c, state_names=["t", "ax", "ay"], action_names=["r", "p"], key_column=0, n_keys=5),
        MostSimilarState(states=s[:, 1:], actions=c, state_names=["ax", "ay"], action_names=["r", "p"], threshold=0.4,
                         similarity_params={"scale": 2.0}),
        LinearCoupling(state_names=["ax", "ay"], action_names=["r", "p"], gain=np.eye(2), offset=[0.1, 0.0], limit_abs=0.5),
    ]


@pytest.mark.parametrize("index", range(4))
def test_round_trip_answers_alike(tmp_path, index):
    policy = _policies()[index]
    prov = {"sessions": ["a.rrd"], "method": policy.kind, "n_points": 300}
    path = save_policy(policy, tmp_path / "p.npz", prov)
    loaded = load_policy(path)
    assert type(loaded) is type(policy)
    assert loaded.state_names == policy.state_names and loaded.action_names == policy.action_names
    assert loaded.provenance == prov
    meta = read_policy_meta(path)
    assert meta["kind"] == policy.kind and meta["provenance"] == prov and meta["saved_utc"].endswith("Z")
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = np.concatenate([[rng.integers(0, 5)], rng.normal(0, 6, 2)])[-len(policy.state_names):]
        a, b = policy.correction(q), loaded.correction(q)
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_allclose(a, b)


def test_bad_files_name_the_problem(tmp_path):
    with pytest.raises(PolicyFileError, match="no such"):
        load_policy(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"\x00" * 64)
    with pytest.raises(PolicyFileError, match="junk.npz: not a policy file"):
        load_policy(junk)
    no_meta = tmp_path / "nometa.npz"
    np.savez(no_meta, x=np.zeros(3))
    with pytest.raises(PolicyFileError, match="no 'meta'"):
        load_policy(no_meta)
    good = save_policy(_policies()[3], tmp_path / "good.npz", {})

    def rewrite(name, **changes):
        with np.load(good) as data:
            meta = json.loads(bytes(data["meta"]).decode())
            arrays = {k: data[k] for k in data.files if k != "meta"}
        meta.update(changes)
        out = tmp_path / name
        np.savez(out, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays)
        return out

    with pytest.raises(PolicyFileError, match="version 99"):
        load_policy(rewrite("v.npz", version=99))
    with pytest.raises(PolicyFileError, match="kind 'magic'"):
        load_policy(rewrite("k.npz", kind="magic"))
    with pytest.raises(PolicyFileError, match="format"):
        load_policy(rewrite("f.npz", format="other"))
    with pytest.raises(PolicyFileError, match="does not load"):
        load_policy(rewrite("n.npz", action_names=["only_one"]))
