"""ADE / FDE of a Social-GAN checkpoint against the constant-velocity baseline.

ADE = mean over agents and predicted steps of |x_hat - x| [m]; FDE the same at the last step.
One-step figures (one generator call of the model's t_pred steps), over every real agent of
every sequence of the split:

- ``ade`` / ``fde``: one sample (z ~ N(0, I), seeded);
- ``ade_best_of_20`` / ``fde_best_of_20``: per agent, the best of 20 samples by ADE;
- ``ade_z0`` / ``fde_z0``: z = 0, the prediction the planner uses;
- ``cv_ade`` / ``cv_fde``: ``ConstantVelocityPredictor`` rolled out for t_pred steps;
- the same single-sample, z = 0 and CV figures over the agents of the interactive sequences (a
  vehicle yields or changes lane) and of the others (plain car following), under
  ``interactive`` / ``plain``; and over the agents that themselves yield (``yielding``) or
  change lane (``merging``) during their window.

Planner-style rollout over the planner's whole horizon (``NNMPCParams.horizon``, 2.4 s = 8 steps
of 0.3 s; ``rollout_horizon_s``), with ``nnmpc.prediction.rollout``, the planner's own loop:
step k + 1 is predicted from the observed centres followed by the predictions of steps 1..k
(each model's own outputs fed back) and, for the ego, its true centres (the plan the planner
conditions on).  The Social-GAN is ``SGANPredictor`` (two-step calls, z = 0, the road frame)
with every agent of the sequence in its scene; a sequence without an ego conditions on nothing.
Errors are over the real agents other than the ego (its future is given):

- ``rollout_ade`` / ``rollout_fde``: the Social-GAN;
- ``rollout_cv_ade`` / ``rollout_cv_fde``: ``ConstantVelocityPredictor`` rolled out the same way
  (from the observed history, its extrapolations fed back);
- the same in each group above, with ``rollout_agents``, the number of agents they are over.

Open loop at the paper's T_pred = 2 s (``horizon_2s_s``; the paper reports ADE 1.872 m and FDE
2.643 m), over every real agent, the ego included and nothing conditioned on its future: the same
rollout (each model's own predictions fed back) to the first frame at or after 2 s, the 2 s
point linearly interpolated between the frames around it.  ADE is the mean over the frames
before 2 s and the 2 s point, FDE the error at 2 s:

- ``ade_2s`` / ``fde_2s``: the Social-GAN (z = 0);
- ``cv_ade_2s`` / ``cv_fde_2s``: constant velocity.

The paper's table gives T_obs = 8 and T_pred = 2 without a unit, and T_obs = 8 can only be
planner steps; read as steps, T_pred = 2 is 0.6 s at dt = 0.3 s.  The same open-loop rollout
gives that reading too, over its first two steps (``horizon_2steps_s``):

- ``ade_2steps`` / ``fde_2steps``: the Social-GAN (z = 0);
- ``cv_ade_2steps`` / ``cv_fde_2steps``: constant velocity.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from nnmpc.prediction import ConstantVelocityPredictor, Predictor, rollout
from nnmpc.sgan import Generator, SGANPredictor, load_generator
from training.dataset import Sequences, load_split
from training.train import masked_ade_fde

BEST_OF = 20
OPEN_LOOP_S = 2.0  # [s] the paper's T_pred read as seconds
OPEN_LOOP_STEPS = 2  # the paper's T_pred read as planner steps


def cv_rollout(obs: np.ndarray, steps: int) -> np.ndarray:
    """Constant-velocity predictions (B, A, steps, 2) from observations (B, A, t_obs, 2)."""
    return rollout(ConstantVelocityPredictor(t_obs=obs.shape[2]), obs, None, steps=steps)


def planner_rollout(
    predictor: Predictor, seq: Sequences, t_obs: int, steps: int, batch: int = 512
) -> np.ndarray:
    """Centres (N, A, steps, 2) [m] that ``predictor`` predicts for the frames t_obs..t_obs +
    steps - 1 of every sequence, by ``nnmpc.prediction.rollout`` (module docstring).

    Each sequence is one scene: its ego (``seq.ego``) is conditioned on its true centres, the
    other real agents are predicted; their entries hold the prediction, the ego's and padding's
    NaN.  Sequences are batched by agent count, ego or none, and road heading (given to the
    predictor).
    """
    if seq.xy.shape[2] < t_obs + steps:
        raise ValueError(
            f"the rollout needs sequences of {t_obs + steps} frames, the dataset has "
            f"{seq.xy.shape[2]}; regenerate it (training dataset)"
        )
    out = np.full((*seq.mask.shape, steps, 2), np.nan)
    has_ego = (seq.ego & seq.mask).any(axis=1)
    keys = np.stack([seq.mask.sum(axis=1), has_ego, seq.heading], axis=1)
    for key in np.unique(keys, axis=0):
        members = np.flatnonzero((keys == key).all(axis=1))
        for start in range(0, len(members), batch):
            idx = members[start : start + batch]
            pred_slot = seq.mask[idx] & ~seq.ego[idx]  # (B, A)
            _, cols = np.nonzero(pred_slot)  # row-major: each sequence's slots in order
            cols = cols.reshape(len(idx), -1)
            agents = seq.xy[idx[:, None], cols, :t_obs]  # (B, K, t_obs, 2)
            ego = ego_future = None
            if key[1]:
                slot = seq.ego[idx].argmax(axis=1)
                ego = seq.xy[idx, slot, :t_obs]
                ego_future = seq.xy[idx, slot, t_obs : t_obs + steps]
            out[idx[:, None], cols] = rollout(
                predictor, agents, ego, ego_future, steps, road_heading=float(key[2])
            )
    return out


def _rollout_errors(gen_path: Path | str, gen: Generator, seq: Sequences, steps: int) -> dict:
    """Per-agent rollout ADE / FDE of the Social-GAN and of CV, over the non-ego real agents,
    and those agents' flag of each group."""
    cfg = gen.cfg
    sgan = SGANPredictor(gen_path, dt=cfg.dt, threads=None, max_agents=seq.mask.shape[1])
    cv = ConstantVelocityPredictor(dt=cfg.dt, t_obs=cfg.t_obs)
    fut = seq.xy[:, :, cfg.t_obs : cfg.t_obs + steps]
    sel = seq.mask & ~seq.ego
    acc: dict[str, np.ndarray] = {}
    for prefix, predictor in (("rollout", sgan), ("rollout_cv", cv)):
        err = np.linalg.norm(planner_rollout(predictor, seq, cfg.t_obs, steps) - fut, axis=-1)
        acc[f"{prefix}_ade"] = err.mean(axis=-1)[sel]
        acc[f"{prefix}_fde"] = err[..., -1][sel]
    flags = {
        "interactive": np.broadcast_to(seq.interactive[:, None], sel.shape)[sel],
        "yielding": seq.yields[sel],
        "merging": seq.merges[sel],
    }
    for name, flag in flags.items():
        acc[f"group_{name}"] = flag
    return acc


def at_time(pred: np.ndarray, fut: np.ndarray, dt: float, horizon: float) -> tuple:
    """(ADE, FDE) [m] over ``(0, horizon]`` of predicted centres ``pred`` against true ones
    ``fut``, both (..., K, 2) at dt, 2 dt, .., K dt >= horizon.  Both positions are
    interpolated linearly to ``horizon`` between the frames around it; FDE is the error there,
    ADE the mean over the frames before ``horizon`` and that point.  Arrays of shape (...)."""
    k = horizon / dt
    lo = int(np.floor(k + 1e-9))  # frames at or before the horizon: 1..lo
    w = k - lo
    if w < 1e-9:
        err = np.linalg.norm(pred[..., :lo, :] - fut[..., :lo, :], axis=-1)
        return err.mean(axis=-1), err[..., -1]
    if lo == 0:
        raise ValueError(f"horizon {horizon} s is shorter than one step of {dt} s")
    p_h = (1 - w) * pred[..., lo - 1, :] + w * pred[..., lo, :]
    f_h = (1 - w) * fut[..., lo - 1, :] + w * fut[..., lo, :]
    err = np.linalg.norm(pred[..., :lo, :] - fut[..., :lo, :], axis=-1)
    fde = np.linalg.norm(p_h - f_h, axis=-1)
    return (err.sum(axis=-1) + fde) / (lo + 1), fde


def _open_loop_errors(gen_path: Path | str, gen: Generator, seq: Sequences) -> dict:
    """ADE / FDE at ``OPEN_LOOP_S`` and at ``OPEN_LOOP_STEPS`` steps of the Social-GAN and of
    CV, means over every real agent, none conditioned on (module docstring)."""
    cfg = gen.cfg
    steps = int(np.ceil(OPEN_LOOP_S / cfg.dt - 1e-9))
    alone = dataclasses.replace(seq, ego=np.zeros_like(seq.ego))
    sgan = SGANPredictor(gen_path, dt=cfg.dt, threads=None, max_agents=seq.mask.shape[1])
    cv = ConstantVelocityPredictor(dt=cfg.dt, t_obs=cfg.t_obs)
    fut = seq.xy[:, :, cfg.t_obs : cfg.t_obs + steps]
    out = {}
    for prefix, predictor in (("", sgan), ("cv_", cv)):
        pred = planner_rollout(predictor, alone, cfg.t_obs, steps)
        for name, horizon in (("2s", OPEN_LOOP_S), ("2steps", OPEN_LOOP_STEPS * cfg.dt)):
            ade, fde = at_time(pred[seq.mask], fut[seq.mask], cfg.dt, horizon)
            out[f"{prefix}ade_{name}"] = float(ade.mean())
            out[f"{prefix}fde_{name}"] = float(fde.mean())
    out["horizon_2steps_s"] = OPEN_LOOP_STEPS * cfg.dt
    return out


def _errors(gen: Generator, seq: Sequences, seed: int, batch: int = 256) -> dict[str, np.ndarray]:
    """Per-agent ADE / FDE arrays of every method, and each agent's interactive flag."""
    cfg = gen.cfg
    g = torch.Generator().manual_seed(seed)
    acc: dict[str, list] = {}
    with torch.inference_mode():
        for start in range(0, len(seq), batch):
            idx = np.arange(start, min(start + batch, len(seq)))
            xy = torch.as_tensor(seq.xy[idx], dtype=torch.float32)
            mask = torch.as_tensor(seq.mask[idx])
            obs, fut = xy[:, :, : cfg.t_obs], xy[:, :, cfg.t_obs : cfg.t_obs + cfg.t_pred]
            heading = torch.as_tensor(seq.heading[idx], dtype=torch.float32)
            shape = (BEST_OF, *mask.shape, cfg.noise_dim)
            samples = gen.sample(obs, mask, torch.randn(shape, generator=g), heading=heading)
            err = torch.linalg.norm(samples - fut[None], dim=-1)  # (K, B, A, T)
            ade_k, fde_k = err.mean(dim=-1), err[..., -1]
            best = ade_k.argmin(dim=0, keepdim=True)
            cv = torch.as_tensor(cv_rollout(seq.xy[idx, :, : cfg.t_obs], cfg.t_pred))
            parts = {  # report key of the ADE and of the FDE: (per-agent ADE, FDE)
                ("ade", "fde"): (ade_k[0][mask], fde_k[0][mask]),
                ("ade_best_of_20", "fde_best_of_20"): (
                    ade_k.gather(0, best)[0][mask],
                    fde_k.gather(0, best)[0][mask],
                ),
                ("ade_z0", "fde_z0"): masked_ade_fde(gen(obs, mask, heading=heading), fut, mask),
                ("cv_ade", "cv_fde"): masked_ade_fde(cv.float(), fut, mask),
            }
            for keys, values in parts.items():
                for key, value in zip(keys, values, strict=True):
                    acc.setdefault(key, []).append(value.numpy())
            m = mask.numpy()
            groups = {
                "interactive": np.broadcast_to(seq.interactive[idx, None], m.shape)[m],
                "yielding": seq.yields[idx][m],
                "merging": seq.merges[idx][m],
            }
            for name, flag in groups.items():
                acc.setdefault(f"group_{name}", []).append(flag)
    return {k: np.concatenate(v) for k, v in acc.items()}


def _group_report(err: dict[str, np.ndarray], keys: tuple[str, ...]) -> tuple[dict, dict]:
    """(mean of each ``keys`` entry over all agents, {group: {key: mean over its agents}, and
    the group's agent count under ``agents``}); groups from the ``group_*`` entries, plus
    ``plain`` (not interactive)."""
    groups = {k[len("group_") :]: err[k] for k in err if k.startswith("group_")}
    groups["plain"] = ~groups["interactive"]
    top = {k: float(err[k].mean()) if len(err[k]) else None for k in keys}
    per = {
        name: {k: (float(err[k][sel].mean()) if sel.any() else None) for k in keys}
        | {"agents": int(sel.sum())}
        for name, sel in groups.items()
    }
    return top, per


def evaluate(model: Path | str, data: Path | str, seed: int = 0) -> dict:
    """The JSON report of ``training eval`` (module docstring)."""
    from nnmpc.nnmpc import NNMPCParams

    gen, cfg, ckpt = load_generator(model)
    horizon = NNMPCParams().horizon
    steps = int(round(horizon / cfg.dt))
    open_steps = int(np.ceil(OPEN_LOOP_S / cfg.dt - 1e-9))
    seq = load_split(data, cfg.t_obs + max(cfg.t_pred, steps, open_steps))
    one = _errors(gen, seq, seed)
    report, per = _group_report(one, tuple(k for k in one if not k.startswith("group_")))
    roll, roll_per = _group_report(
        _rollout_errors(model, gen, seq, steps),
        ("rollout_ade", "rollout_fde", "rollout_cv_ade", "rollout_cv_fde"),
    )
    report |= roll
    report |= _open_loop_errors(model, gen, seq)
    report["horizon_2s_s"] = OPEN_LOOP_S
    for name, group in per.items():
        del group["ade_best_of_20"], group["fde_best_of_20"]  # one-step keys as before
        rp = roll_per[name]
        group |= {k: v for k, v in rp.items() if k != "agents"}
        group |= {"rollout_agents": rp["agents"], "rollout_horizon_s": horizon}
        report[name] = group
    report["ade_ratio_to_cv"] = report["ade"] / report["cv_ade"]
    report["rollout_horizon_s"] = horizon
    report["rollout_ade_ratio_to_cv"] = (
        report["rollout_ade"] / report["rollout_cv_ade"] if report["rollout_cv_ade"] else None
    )
    report["counts"] = {
        "sequences": len(seq),
        "agents": int(seq.mask.sum()),
        "interactive_sequences": int(seq.interactive.sum()),
        "rollout_agents": int((seq.mask & ~seq.ego).sum()),
        "sequences_with_ego": int((seq.mask & seq.ego).any(axis=1).sum()),
    }
    report["model"] = {"t_obs": cfg.t_obs, "t_pred": cfg.t_pred, "dt": cfg.dt}
    return report
