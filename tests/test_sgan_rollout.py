"""Planner-style rollouts of the predictors: ``training eval``'s rollout figures, on synthetic
sequences whose answers are known, and the training rollout against the planner's own path."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
import torch

from nnmpc.prediction import ConstantVelocityPredictor, rollout
from nnmpc.sgan import (
    Generator,
    PlanningGenerator,
    SGANConfig,
    SGANPredictor,
    load_generator,
    save_checkpoint,
)
from training.dataset import DatasetError
from training.evaluate import at_time, evaluate, planner_rollout
from training.train import ARCHITECTURES

T_OBS, STEPS, DT = 8, 8, 0.3


def _write_split(folder, seqs):
    """``sequences.parquet`` of ``seqs``: (positions (n, T, 2), ego slot or None, yields (n,))."""
    rows = []
    for s, (xy, ego, yields) in enumerate(seqs):
        n, t, _ = xy.shape
        for f in range(t):
            for a in range(n):
                rows.append(
                    dict(
                        seq=s, scene=100 + s, frame=f, agent=a, name=f"v{a}",
                        x=xy[a, f, 0], y=xy[a, f, 1], interactive=bool(yields.any()),
                        yields=bool(yields[a]), merges=False, ego=a == ego, heading=0.0,
                    )
                )  # fmt: skip
    folder.mkdir(parents=True)
    pd.DataFrame(rows).to_parquet(folder / "sequences.parquet", index=False)


def _synthetic(t_total=T_OBS + STEPS):
    """Two sequences: an ego and two vehicles that drive at constant velocity while observed,
    then brake; three vehicles and no ego.  The ego's future jumps 6 m on purpose: it is given,
    never judged."""
    rng = np.random.default_rng(3)
    k = np.arange(t_total)[:, None]
    seqs = []
    for n, ego in ((3, 0), (3, None)):
        xy = np.zeros((n, t_total, 2))
        for a in range(n):
            v = np.array([rng.uniform(1.0, 5.0), rng.uniform(-0.2, 0.2)])
            start = np.array([10.0 * a, 3.2 * (a % 2)])
            fut = np.maximum(k - (T_OBS - 1), 0)
            xy[a] = start + v * k - 0.08 * fut**2 * np.array([1.0, 0.0])  # braking after obs
        if ego is not None:
            xy[ego, T_OBS:] += [6.0, 0.0]
        seqs.append((xy, ego, np.array([True, False, False])))
    return seqs


def test_eval_rolls_constant_velocity_out_as_an_explicit_extrapolation(tmp_path):
    seqs = _synthetic()
    _write_split(tmp_path / "test", seqs)
    rep = evaluate("default", tmp_path / "test")
    ade, fde, yield_ade = [], [], []
    for xy, ego, yields in seqs:
        v = xy[:, T_OBS - 1] - xy[:, T_OBS - 2]  # exact: the observation is linear
        cv = xy[:, T_OBS - 1, None] + v[:, None] * np.arange(1, STEPS + 1)[:, None]
        err = np.linalg.norm(cv - xy[:, T_OBS:], axis=-1)  # (n, STEPS)
        judged = np.arange(len(xy)) != ego
        ade += list(err.mean(axis=1)[judged])
        fde += list(err[:, -1][judged])
        yield_ade += list(err.mean(axis=1)[judged & yields])
    assert rep["rollout_cv_ade"] == pytest.approx(np.mean(ade), abs=1e-9)
    assert rep["rollout_cv_fde"] == pytest.approx(np.mean(fde), abs=1e-9)
    assert rep["yielding"]["rollout_cv_ade"] == pytest.approx(np.mean(yield_ade), abs=1e-9)
    assert rep["counts"]["rollout_agents"] == len(ade) == 5
    assert rep["rollout_horizon_s"] == pytest.approx(2.4)
    assert np.isfinite(rep["rollout_ade"]) and rep["rollout_ade"] >= 0
    for group in ("interactive", "yielding", "merging", "plain"):
        for key in ("rollout_ade", "rollout_fde", "rollout_cv_ade", "rollout_cv_fde"):
            assert key in rep[group]
        assert rep[group]["rollout_horizon_s"] == pytest.approx(2.4)
    assert rep["merging"]["rollout_agents"] == 0 and rep["merging"]["rollout_ade"] is None


def test_eval_reports_the_papers_2_s_open_loop_with_the_ego_predicted_too(tmp_path):
    """ade_2s / fde_2s: every agent (the ego too, nothing conditioned), positions interpolated
    to 2.0 s between the 1.8 s and 2.1 s frames; constant velocity checked exactly."""
    seqs = _synthetic()
    _write_split(tmp_path / "test", seqs)
    rep = evaluate("default", tmp_path / "test")
    dt = 0.3
    ade, fde = [], []
    for xy, _, _ in seqs:
        v = xy[:, T_OBS - 1] - xy[:, T_OBS - 2]
        steps = np.arange(1, 8)[:, None]  # 0.3 .. 2.1 s
        cv = xy[:, T_OBS - 1, None] + v[:, None] * steps
        true = xy[:, T_OBS : T_OBS + 7]
        w = 2.0 / dt - 6  # 2.0 s between frames 6 (1.8 s) and 7 (2.1 s)
        at2 = np.linalg.norm(
            ((1 - w) * cv[:, 5] + w * cv[:, 6]) - ((1 - w) * true[:, 5] + w * true[:, 6]), axis=-1
        )
        err = np.linalg.norm(cv[:, :6] - true[:, :6], axis=-1)
        ade += list((err.sum(axis=1) + at2) / 7)
        fde += list(at2)
    assert len(ade) == 6  # the two egos are judged here
    assert rep["cv_ade_2s"] == pytest.approx(np.mean(ade), abs=1e-9)
    assert rep["cv_fde_2s"] == pytest.approx(np.mean(fde), abs=1e-9)
    assert rep["horizon_2s_s"] == 2.0
    assert np.isfinite(rep["ade_2s"]) and np.isfinite(rep["fde_2s"])
    # the paper's T_pred = 2 read as planner steps: 0.6 s, frames 1 and 2, no interpolation
    two = []
    for xy, _, _ in seqs:
        v = xy[:, T_OBS - 1] - xy[:, T_OBS - 2]
        cv = xy[:, T_OBS - 1, None] + v[:, None] * np.arange(1, 3)[:, None]
        two.append(np.linalg.norm(cv - xy[:, T_OBS : T_OBS + 2], axis=-1))
    two = np.concatenate(two)
    assert rep["horizon_2steps_s"] == pytest.approx(0.6)
    assert rep["cv_ade_2steps"] == pytest.approx(two.mean(), abs=1e-9)
    assert rep["cv_fde_2steps"] == pytest.approx(two[:, 1].mean(), abs=1e-9)
    assert 0 < rep["cv_ade_2steps"] < rep["cv_ade_2s"] and np.isfinite(rep["ade_2steps"])
    # ADE over (0, 2 s] lies between the one-step ADE and the 2.4 s rollout's for CV here
    assert rep["cv_fde_2s"] > rep["cv_ade_2s"] > 0


def test_open_loop_error_at_a_horizon_between_frames():
    pred = np.zeros((1, 3, 2))
    fut = np.array([[[1.0, 0.0], [2.0, 0.0], [4.0, 0.0]]])
    ade, fde = at_time(pred, fut, 1.0, 2.5)  # 2.5: halfway between frames 2 and 3
    assert fde[0] == pytest.approx(3.0) and ade[0] == pytest.approx((1 + 2 + 3) / 3)
    ade, fde = at_time(pred, fut, 1.0, 2.0)  # on a frame: no interpolation
    assert fde[0] == pytest.approx(2.0) and ade[0] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="shorter than one step"):
        at_time(pred, fut, 1.0, 0.5)


def test_eval_refuses_sequences_too_short_for_the_rollout(tmp_path):
    _write_split(tmp_path / "test", [(xy[:, :10], e, y) for xy, e, y in _synthetic()])
    with pytest.raises(DatasetError, match="at least 16"):
        evaluate("default", tmp_path / "test")


def test_eval_rollout_is_the_planners_prediction_path():
    """``planner_rollout`` with ``SGANPredictor`` is ``nnmpc.prediction.rollout``, scene by scene,
    and the differentiable ``Generator.rollout`` of training gives the same numbers."""
    seqs = _synthetic()
    rng = np.random.default_rng(5)
    for xy, _, _ in seqs:
        xy += rng.normal(0.0, 0.1, xy.shape)  # noisy, as the data
    gen, cfg, _ = load_generator("default")
    pred = SGANPredictor("default", threads=None, max_agents=12)

    class Split:  # the fields of ``Sequences`` that the rollout reads
        xy = np.stack([s[0] for s in seqs])
        mask = np.ones(xy.shape[:2], dtype=bool)
        ego = np.array([[True, False, False], [False] * 3])
        heading = np.zeros(2)

    got = planner_rollout(pred, Split, T_OBS, STEPS)
    assert np.isnan(got[0, 0]).all() and np.isfinite(got[0, 1:]).all()
    calls = pred.calls
    xy = Split.xy
    direct = rollout(
        pred, xy[:1, 1:, :T_OBS], xy[0:1, 0, :T_OBS], xy[0:1, 0, T_OBS:], STEPS, road_heading=0.0
    )
    assert pred.calls - calls == STEPS // 2  # two-step calls, as in the planner
    np.testing.assert_allclose(got[0, 1:], direct[0])
    alone = rollout(pred, xy[1:, :, :T_OBS], None, steps=STEPS, road_heading=0.0)
    np.testing.assert_allclose(got[1], alone[0])
    obs = torch.as_tensor(xy[:, :, :T_OBS], dtype=torch.float32)
    fut = torch.as_tensor(xy[:, :, T_OBS:], dtype=torch.float32)
    with torch.inference_mode():
        mine = gen.rollout(
            obs, torch.ones(2, 3, dtype=torch.bool), STEPS, known=torch.as_tensor(Split.ego),
            known_future=fut, heading=torch.zeros(2),
        )  # fmt: skip
    np.testing.assert_allclose(mine[0, 1:].numpy(), got[0, 1:], atol=2e-4)
    np.testing.assert_allclose(mine[1].numpy(), got[1], atol=2e-4)
    np.testing.assert_array_equal(mine[0, 0].numpy(), xy[0, 0, T_OBS:].astype(np.float32))


def test_constant_velocity_rollout_feeds_its_extrapolations_back():
    agents = np.cumsum(np.full((1, 2, 8, 2), [0.5, 0.1]), axis=2)
    agents[0, 1, -1] += [0.4, 0.0]  # a last jump: the window of 2 averages it in, then settles
    cv = ConstantVelocityPredictor()
    out = rollout(cv, agents, None, steps=3)
    hist = list(agents[0, 1])
    for _ in range(3):
        hist.append(hist[-1] + (hist[-1] - hist[-3]) / 2)
    np.testing.assert_allclose(out[0, 1], np.array(hist[-3:]))
    np.testing.assert_allclose(out[0, 0], agents[0, 0, -1] + np.outer([1, 2, 3], [0.5, 0.1]))
    with pytest.raises(ValueError, match="plan"):
        rollout(cv, agents, agents[:, 0], agents[:, 0, :2], steps=3)


def test_rollout_steps_is_a_checked_config_field(tmp_path):
    tiny = dataclasses.replace(SGANConfig(), **ARCHITECTURES["compact"], rollout_steps=8)
    save_checkpoint(tmp_path / "r.pt", tiny, Generator(tiny))
    assert load_generator(tmp_path / "r.pt")[1].rollout_steps == 8
    assert SGANConfig().rollout_steps == 0
    with pytest.raises(ValueError, match="rollout_steps"):
        SGANConfig(rollout_steps=-1)
    # weights_only loading: the shipped checkpoint holds plain containers and tensors only.
    assert isinstance(torch.load(tmp_path / "r.pt", weights_only=True)["config"], dict)


@pytest.mark.parametrize("shape", [(18, 7), (1, 3), (4, 13)])
@pytest.mark.parametrize("heading", [0.3, None])
def test_the_numpy_planning_call_is_the_torch_generator(shape, heading):
    """``PlanningGenerator`` (what the planner calls) against ``Generator`` (what was trained):
    the same predictions to float32 rounding, far below a millimetre, with the ego row dropped
    and a batch of identical scenes computed once."""
    gen, _, _ = load_generator("default")
    fast = PlanningGenerator(gen)
    b, a = shape
    rng = np.random.default_rng(b * a)
    obs = np.cumsum(rng.normal([1.0, 0.05], 0.3, (b, a, T_OBS, 2)), axis=2)
    obs = (obs + rng.normal(0.0, 30.0, (b, a, 1, 2))).astype(np.float32)
    head = None if heading is None else torch.full((b,), heading)
    with torch.inference_mode():
        ref = gen(torch.as_tensor(obs), torch.ones(b, a, dtype=torch.bool), steps=2, heading=head)
    np.testing.assert_allclose(fast(obs, heading, 2, first=1), ref[:, 1:].numpy(), atol=1e-4)
    same = np.broadcast_to(obs[:1], obs.shape)
    with torch.inference_mode():
        ref = gen(torch.as_tensor(same.copy()), torch.ones(b, a, dtype=torch.bool), steps=3,
                  heading=None if head is None else head)  # fmt: skip
    np.testing.assert_allclose(fast(same, heading, 3), ref.numpy(), atol=1e-4)


@pytest.mark.parametrize("paper_size", [False, True])
def test_candidate_scenes_alike_but_for_the_ego_match_each_scene_alone(paper_size):
    """Scenes that differ only in the ego (the planner's second call) share the other agents'
    encoder states and pooling pairs; each prediction is what that scene alone gives."""
    torch.manual_seed(0)
    gen = Generator(SGANConfig()) if paper_size else load_generator("default")[0]
    fast = PlanningGenerator(gen)
    rng = np.random.default_rng(3)
    obs = np.cumsum(rng.normal([1.0, 0.05], 0.3, (1, 7, T_OBS, 2)), axis=2)
    obs = np.repeat(obs + rng.normal(0.0, 15.0, (1, 7, 1, 2)), 5, axis=0).astype(np.float32)
    obs[:, 0, -2:] += rng.normal(0.0, 0.5, (5, 2, 2)).astype(np.float32)  # the ego's plans
    together = fast(obs, 0.2, 2, first=1)
    alone = np.concatenate([fast(obs[i : i + 1], 0.2, 2, first=1) for i in range(5)])
    np.testing.assert_allclose(together, alone, atol=2e-5)
    assert np.abs(together[1:] - together[:1]).max() > 2e-4  # the ego's plan matters


def test_equal_candidate_scenes_are_computed_once_and_each_answered():
    """Candidates whose plans agree so far give equal scenes: a batch with repeats answers each
    as the batch of the distinct scenes does, to the bit (scene 0, the origin's, stays first)."""
    fast = PlanningGenerator(load_generator("default")[0])
    rng = np.random.default_rng(5)
    obs = np.cumsum(rng.normal([1.0, 0.05], 0.3, (1, 7, T_OBS, 2)), axis=2)
    obs = np.repeat(obs + rng.normal(0.0, 15.0, (1, 7, 1, 2)), 4, axis=0).astype(np.float32)
    obs[:, 0, -2:] += rng.normal(0.0, 0.5, (4, 2, 2)).astype(np.float32)
    order = [0, 1, 1, 2, 0, 3, 3]
    np.testing.assert_array_equal(
        fast(obs[order], 0.2, 2, first=1), fast(obs, 0.2, 2, first=1)[order]
    )


def test_large_products_through_torch_agree_with_numpy():
    """The paper-size pooling layer's product goes to torch's GEMM: float32 rounding apart,
    the numbers numpy gives."""
    from nnmpc.sgan import TORCH_GEMM, _product

    rng = np.random.default_rng(0)
    a = rng.normal(size=(300, 512)).astype(np.float32)
    w = rng.normal(size=(512, 1024)).astype(np.float32)
    assert a.shape[0] * w.size >= TORCH_GEMM
    np.testing.assert_allclose(_product(a, w), a @ w, rtol=1e-4, atol=1e-3)
    small = a[:2, :8] @ w[:8, :8]
    np.testing.assert_array_equal(_product(a[:2, :8].copy(), w[:8, :8].copy()), small)
