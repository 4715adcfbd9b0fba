"""Adversarial training of the Social-GAN (Gupta et al. 2018).

Per batch of ``batch_size`` sequences (observed o = x_{1..t_obs}, future f = x_{t_obs+1..T}):

Scenes enter both networks in their road's frame (``Sequences.heading``).

- discriminator: L_D = BCE(D([o, f]), 1) + BCE(D([o, G(o, z)]), 0), z ~ N(0, I);
- generator: L_G = BCE(D([o, G(o, z_1)]), 1) + ``l2_weight`` * min_k (1 / (n T_pred))
  sum_{agents, steps} |G(o, z_k) - f|^2 over k = 1..``best_of_k`` (the variety loss).

With ``rollout_steps`` R > 0 (training on rollouts), G(o, z) is instead ``Generator.rollout``:
R steps predicted as the planner predicts them (two-step calls on the last t_obs centres, the
generator's own predictions fed back, the ego following its true future, the plan it would be),
and both losses are over the R steps of the agents other than the ego, n of them; gradients
flow through the fed-back predictions.

Both with Adam at the config's learning rates.  After every epoch the full training state is
written to ``last.pt`` (atomically) and the generator with the best validation ADE (z = 0, the
planner's use) to ``best.pt``: the ADE of the planner-style rollout over the planner's horizon
(``val_rollout_ade``, as ``training eval``'s ``rollout_ade``) when the validation sequences are
long enough, else the one-step ADE (``val_ade``).  Rerunning on the same folder resumes after
the last finished epoch.  On CPU a seed fixes everything: the shuffle and the noise of epoch e
are drawn from (seed, e), so a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from cosim.usage import check_writable
from nnmpc.safe_write import save_figure_as, write_own
from nnmpc.sgan import (
    CheckpointError,
    Discriminator,
    Generator,
    SGANConfig,
    read_checkpoint,
    rotate,
    save_checkpoint,
)
from training.dataset import Sequences, load_split

LAST, BEST, HISTORY, CURVE = "last.pt", "best.pt", "history.json", "curve.png"

# A compact architecture: the paper's Table with narrower layers.  The paper's own sizes cost
# about 57 ms per planning-time call (14 candidates x 13 agents, one core), this one 1-3 ms.
ARCHITECTURES = {
    "paper": {},
    "compact": {
        "embedding_dim": 16,
        "mlp_dim": 64,
        "bottleneck_dim": 32,
        "pool_hidden_dim": 64,
        "encoder_h_dim": 32,
        "decoder_h_dim": 32,
        "disc_h_dim": 32,
    },
}


def masked_ade_fde(pred: torch.Tensor, fut: torch.Tensor, mask: torch.Tensor) -> tuple:
    """Per-agent ADE and FDE [m] of ``pred``, ``fut`` (..., A, T, 2), over real agents only."""
    err = torch.linalg.norm(pred - fut, dim=-1)  # (..., A, T)
    return err.mean(dim=-1)[..., mask], err[..., -1][..., mask]


def _tensors(seq: Sequences, idx: np.ndarray, t_obs: int, device: torch.device):
    """(obs, future, mask, road heading, ego flags) of sequences ``idx``, padded only to the
    most agents among them."""
    a = int(seq.mask[idx].sum(axis=1).max())
    xy = torch.as_tensor(seq.xy[idx, :a], dtype=torch.float32, device=device)
    mask = torch.as_tensor(seq.mask[idx, :a], device=device)
    heading = torch.as_tensor(seq.heading[idx], dtype=torch.float32, device=device)
    ego = torch.as_tensor(seq.ego[idx, :a] & seq.mask[idx, :a], device=device)
    return xy[:, :, :t_obs], xy[:, :, t_obs:], mask, heading, ego


def _disc_input(obs, traj_future, mask, heading):
    """Whole trajectories of real agents (N, T, 2) in their road's frame."""
    c, s = torch.cos(heading), torch.sin(heading)
    traj = torch.cat([obs, traj_future], dim=2)
    b, a, t, _ = traj.shape
    return rotate(traj.reshape(b, a * t, 2), c, -s).reshape(b, a, t, 2)[mask]


def _predict(
    gen: Generator,
    obs: torch.Tensor,
    fut: torch.Tensor,
    mask: torch.Tensor,
    heading: torch.Tensor,
    ego: torch.Tensor,
    noise: torch.Tensor | None,
    steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(predictions (B, A, steps, 2), the agents they are judged on (B, A)) of one call
    (``steps`` <= t_pred: every real agent) or of a planner-style rollout (``rollout_steps``:
    the real agents but the ego, whose true future is its plan)."""
    if gen.cfg.rollout_steps == 0 and steps <= gen.cfg.t_pred:
        return gen(obs, mask, noise, steps=steps, heading=heading), mask
    pred = gen.rollout(obs, mask, steps, known=ego, known_future=fut, noise=noise, heading=heading)
    return pred, mask & ~ego


def validation_ade(
    gen: Generator,
    seq: Sequences,
    device: torch.device,
    batch: int = 512,
    rollout_steps: int = 0,
) -> float:
    """Mean ADE [m] with z = 0: of one call over all real agents of ``seq``, or (``rollout_steps``
    > 0) of a planner-style rollout of that many steps over the real agents but the ego."""
    errs = []
    with torch.inference_mode():
        for start in range(0, len(seq), batch):
            idx = np.arange(start, min(start + batch, len(seq)))
            obs, fut, mask, heading, ego = _tensors(seq, idx, gen.cfg.t_obs, device)
            if rollout_steps:
                fut = fut[:, :, :rollout_steps]
                pred = gen.rollout(
                    obs, mask, rollout_steps, known=ego, known_future=fut, heading=heading
                )
                judged = mask & ~ego
            else:
                fut, judged = fut[:, :, : gen.cfg.t_pred], mask
                pred = gen(obs, mask, heading=heading)
            ade, _ = masked_ade_fde(pred, fut, judged)
            errs.append(ade)
    return float(torch.cat(errs).mean())


def train(
    data: Path,
    out: Path,
    cfg: SGANConfig,
    epochs: int,
    seed: int = 0,
    device: torch.device | str = "cpu",
    progress: bool = True,
    patience: int = 0,
) -> dict:
    """Train (or resume) into ``out``; returns the history (per epoch: losses, val ADE, time).

    ``patience`` > 0 stops early, after that many epochs without a better selection score
    (``best.pt``'s measure) than the best so far; ``epochs`` stays the most there will be.  A
    stop is read from the history, so rerunning a stopped training does nothing more."""
    if not (isinstance(epochs, int) and epochs >= 1):
        raise ValueError(f"--epochs must be an integer >= 1, got {epochs!r}")
    if not (isinstance(patience, int) and patience >= 0):
        raise ValueError(f"--patience must be an integer >= 0, got {patience!r}")
    from nnmpc.nnmpc import NNMPCParams

    device = torch.device(device)
    data, out = Path(data), Path(out)
    check_writable(out)
    # A resumed checkpoint is read first: a file that is not plain data is refused before
    # anything else happens.
    resumed = read_checkpoint(out / LAST, device) if (out / LAST).is_file() else None
    steps = max(cfg.t_pred, cfg.rollout_steps)  # of the losses
    train_set = load_split(data / "train", cfg.t_obs + steps)
    horizon = int(round(NNMPCParams().horizon / cfg.dt))  # the planner's, for the selection
    val_frames = load_split(data / "val").xy.shape[2]
    val_rollout = horizon if val_frames >= cfg.t_obs + horizon else 0
    val_set = load_split(data / "val", cfg.t_obs + max(steps, val_rollout))
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(seed)
    gen, disc = Generator(cfg).to(device), Discriminator(cfg).to(device)
    opt_g = torch.optim.Adam(gen.parameters(), lr=cfg.g_learning_rate)
    opt_d = torch.optim.Adam(disc.parameters(), lr=cfg.d_learning_rate)
    history: list[dict] = []
    start, best = 0, float("inf")
    if resumed is not None:
        ckpt = resumed
        if ckpt["config"] != cfg.to_dict() or ckpt.get("seed") != seed:
            raise CheckpointError(
                f"{str(out / LAST)!r} was trained with another config or seed; "
                "use a new --out folder"
            )
        try:
            gen.load_state_dict(ckpt["generator"])
            disc.load_state_dict(ckpt["discriminator"])
            opt_g.load_state_dict(ckpt["opt_g"])
            opt_d.load_state_dict(ckpt["opt_d"])
            start, best, history = ckpt["epoch"], float(ckpt["best_val_ade"]), ckpt["history"]
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            what = f"no {exc}" if isinstance(exc, KeyError) else str(exc).splitlines()[0]
            raise CheckpointError(f"{str(out / LAST)!r} cannot be resumed: {what}") from None
        if isinstance(start, bool) or not isinstance(start, int) or not 0 <= start <= epochs:
            raise CheckpointError(f"{str(out / LAST)!r} cannot be resumed: epoch {start!r}")
        if not isinstance(history, list):
            raise CheckpointError(f"{str(out / LAST)!r} cannot be resumed: history {history!r}")
    out.mkdir(parents=True, exist_ok=True)
    n = len(train_set)
    n_batches = max(1, n // cfg.batch_size)
    for epoch in range(start, epochs):
        if _stale(history, patience):
            break
        t0 = time.perf_counter()
        gen.train()
        disc.train()
        rng = torch.Generator().manual_seed(seed * 100_003 + epoch)
        torch.manual_seed(seed * 100_003 + epoch)
        perm = torch.randperm(n, generator=rng).numpy()
        sums = {"g_adv": 0.0, "g_l2": 0.0, "d": 0.0}
        bar = tqdm(
            range(n_batches),
            desc=f"epoch {epoch + 1}/{epochs}",
            disable=not progress,
            leave=False,
        )
        for b in bar:
            idx = perm[b * cfg.batch_size : (b + 1) * cfg.batch_size]
            obs, fut, mask, heading, ego = _tensors(train_set, idx, cfg.t_obs, device)
            fut = fut[:, :, :steps]
            noise_shape = (*mask.shape, cfg.noise_dim)
            # Discriminator step.
            with torch.no_grad():
                z = torch.randn(noise_shape, device=device)
                fake, judged = _predict(gen, obs, fut, mask, heading, ego, z, steps)
            logit_real = disc(_disc_input(obs, fut, judged, heading))
            logit_fake = disc(_disc_input(obs, fake, judged, heading))
            d_loss = F.binary_cross_entropy_with_logits(
                logit_real, torch.ones_like(logit_real)
            ) + F.binary_cross_entropy_with_logits(logit_fake, torch.zeros_like(logit_fake))
            opt_d.zero_grad()
            d_loss.backward()
            opt_d.step()
            # Generator step: adversarial loss of the first sample, variety loss over k.
            noise = torch.randn((cfg.best_of_k, *noise_shape), device=device)
            if cfg.rollout_steps:  # the K samples side by side in one batch
                k = cfg.best_of_k
                preds, judged = _predict(
                    gen, obs.repeat(k, 1, 1, 1), fut.repeat(k, 1, 1, 1), mask.repeat(k, 1),
                    heading.repeat(k), ego.repeat(k, 1), noise.flatten(0, 1), steps,
                )  # fmt: skip
                preds, judged = preds.unflatten(0, (k, -1)), judged[: len(idx)]
            else:
                preds, judged = gen.sample(obs, mask, noise, heading=heading), mask
            sq = ((preds - fut[None]) ** 2).sum(dim=-1).mean(dim=-1)  # (K, B, A)
            per_seq = (sq * judged).sum(dim=-1) / judged.sum(dim=-1).clamp_min(1)  # (K, B)
            g_l2 = per_seq.min(dim=0).values.mean()
            logit = disc(_disc_input(obs, preds[0], judged, heading))
            g_adv = F.binary_cross_entropy_with_logits(logit, torch.ones_like(logit))
            g_loss = g_adv + cfg.l2_weight * g_l2
            opt_g.zero_grad()
            g_loss.backward()
            opt_g.step()
            sums["g_adv"] += g_adv.item()
            sums["g_l2"] += g_l2.item()
            sums["d"] += d_loss.item()
            bar.set_postfix(
                g=f"{sums['g_adv'] / (b + 1):.3f}",
                l2=f"{sums['g_l2'] / (b + 1):.3f}",
                d=f"{sums['d'] / (b + 1):.3f}",
            )
        gen.eval()
        val_ade = validation_ade(gen, val_set, device)
        row = {k: v / n_batches for k, v in sums.items()}
        row.update(epoch=epoch + 1, val_ade=val_ade)
        score = val_ade
        if val_rollout:
            score = row["val_rollout_ade"] = validation_ade(
                gen, val_set, device, rollout_steps=val_rollout
            )
        row["seconds"] = time.perf_counter() - t0
        history.append(row)
        if progress:
            roll = f"  rollout {row['val_rollout_ade']:.3f} m" if val_rollout else ""
            tqdm.write(
                f"epoch {epoch + 1}/{epochs}: g_adv {row['g_adv']:.3f}  l2 {row['g_l2']:.3f}  "
                f"d {row['d']:.3f}  val ADE {val_ade:.3f} m{roll}  ({row['seconds']:.0f} s)"
            )
        if score < best:
            best = score
            save_checkpoint(
                out / BEST, cfg, gen, epoch=epoch + 1, val_ade=val_ade, seed=seed,
                val_rollout_ade=row.get("val_rollout_ade"),
            )  # fmt: skip
        save_checkpoint(
            out / LAST,
            cfg,
            gen,
            discriminator=disc.state_dict(),
            opt_g=opt_g.state_dict(),
            opt_d=opt_d.state_dict(),
            epoch=epoch + 1,
            best_val_ade=best,
            history=history,
            seed=seed,
        )
        write_own(out / HISTORY, json.dumps(history, indent=1))
        plot_history(history, out / CURVE)
    measure = (
        f"rollout ADE over {val_rollout} planner steps" if val_rollout else "one-call ADE"
    )  # what best.pt was chosen by (the epochs' val_rollout_ade, else val_ade)
    return {"epochs": history, "best_val_ade": best, "best_measure": measure,
            "stopped_early": _stale(history, patience) and len(history) < epochs}  # fmt: skip


def plot_history(history: list[dict], path: Path) -> None:
    """The learning curve of ``history`` (``history.json``'s rows): per epoch the validation
    ADE [m] (one call of t_pred steps, and over planner-style rollouts where measured), the
    best epoch marked, and the generator's L2 (variety) loss [m^2] on its own axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [row["epoch"] for row in history]
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    ax.plot(epochs, [row["val_ade"] for row in history], "o-", ms=3, label="val ADE, one call")
    scores = [row.get("val_rollout_ade", row["val_ade"]) for row in history]
    if any("val_rollout_ade" in row for row in history):
        ax.plot(epochs, scores, "s-", ms=3, label="val ADE, rollout")
    k = int(np.argmin(scores))
    ax.plot(epochs[k], scores[k], "*", ms=12, color="crimson", label=f"best (epoch {epochs[k]})")
    ax.set_xlabel("epoch")
    ax.set_ylabel("validation ADE [m]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    loss = ax.twinx()
    loss.plot(epochs, [row["g_l2"] for row in history], ":", color="grey", label="train L2")
    loss.set_ylabel("generator L2 loss [m^2]", color="grey")
    lines = ax.get_legend_handles_labels()
    more = loss.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper right")
    fig.tight_layout()
    save_figure_as(fig, path, dpi=110)
    plt.close(fig)


def _stale(history: list[dict], patience: int) -> bool:
    """Whether the last ``patience`` epochs of ``history`` brought no better selection score
    than the epochs before them (never with ``patience`` 0)."""
    if patience <= 0 or len(history) <= patience:
        return False
    scores = [row.get("val_rollout_ade", row["val_ade"]) for row in history]
    return min(scores[-patience:]) >= min(scores[:-patience])
