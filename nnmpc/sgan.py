"""Social-GAN trajectory predictor (Gupta et al. 2018; paper §III-C).

A *scene* is a padded group of agents observed at ``t_obs`` positions spaced ``dt``:

    obs  (B, A, t_obs, 2)  [m] centres, oldest first; B scenes of up to A agents
    mask (B, A)            True for real agents, False for padding

Generator:

1. Encoder: each agent's relative displacements dx_t = x_t - x_{t-1} (t_obs - 1 of them), embedded
   by a linear layer, run through an LSTM -> h_i (``encoder_h_dim``).
2. Pooling: for every pair (i, j) of one scene, the position of j relative to i at the last
   observation, (x_j - x_i) / ``pos_scale``, embedded and concatenated with h_j, through an MLP
   (``pool_hidden_dim``, ``bottleneck_dim``), max-pooled over j -> P_i.
3. Decoder: h0 = [MLP(h_i, P_i) (``decoder_h_dim`` - ``noise_dim``), z_i], z_i ~ N(0, I) (z = 0 at
   planning time); an LSTM cell fed with the embedded last displacement emits the next
   displacement through a linear layer, ``t_pred`` times.

Discriminator: an LSTM (``disc_h_dim``) over the embedded displacements of the whole trajectory
(observed and predicted), then an MLP classifier -> one logit per agent.

Scenes are rotated into the road's frame (the road's heading ``heading`` (B,) [rad] along +x)
before they enter the networks, so one model serves any road direction; every prediction is
rotated back.  Without a heading, the frame of the scene's traffic flow is used (the summed
observed displacement of all agents along +x; no rotation when that is shorter than ``STILL``).
The road frame is preferred: the flow of a standing queue is sensor noise.

At planning time (``SGANPredictor``, through ``PlanningGenerator``: the same forward pass in
numpy) the generator is called with two steps every other horizon step, on the last ``t_obs``
centres of each agent: observed ones, then its own predictions fed back, and the ego's planned
centres.  ``Generator.rollout`` is that use as one differentiable call, for training on whole
horizons (``rollout_steps``).
"""

from __future__ import annotations

import dataclasses
import io
import math
import pickle
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from threadpoolctl import threadpool_limits
from torch import nn

from nnmpc.prediction import ConstantVelocityPredictor, Predictor

DEFAULT_MODEL = Path(__file__).with_name("models") / "sgan_default.pt"
# The shipped checkpoints by short name (nnmpc/models/MODEL_CARD.md): the compact model is the
# default; "paper-size" has the layer sizes of the paper's table.
MODELS = {
    "default": DEFAULT_MODEL,
    "compact": DEFAULT_MODEL,
    "paper-size": DEFAULT_MODEL.with_name("sgan_paper_size.pt"),
}
STILL = 1e-3  # [m] a scene whose summed displacement is shorter than this keeps its frame
# [multiply-adds] products larger than this go to torch's GEMM, which is about 30 % faster than
# numpy's OpenBLAS here on the paper-size pooling layer; smaller ones stay in numpy, whose call
# costs less (and whose results the shipped model's runs were measured with)
TORCH_GEMM = 1e7
SHARED_ORIGIN = 50.0  # [m] candidate scenes whose origins are this close share the first's
PLANNING_CALL_STEPS = 2  # steps per generator call at planning time (``SGANPredictor``)


@dataclass(frozen=True)
class SGANConfig:
    """Architecture and training hyperparameters; defaults are the paper's Table."""

    t_obs: int = 8  # observed positions
    t_pred: int = 2  # predicted positions
    dt: float = 0.3  # [s] spacing of positions
    embedding_dim: int = 64
    mlp_dim: int = 256  # hidden width of the decoder-context MLP and the classifier
    encoder_h_dim: int = 32  # generator encoder
    decoder_h_dim: int = 64  # generator decoder
    disc_h_dim: int = 64  # discriminator encoder
    bottleneck_dim: int = 1024  # pooling output
    pool_hidden_dim: int = 512  # hidden width of the pooling MLP (reference implementation)
    noise_dim: int = 8
    pos_scale: float = 10.0  # [m] relative positions are divided by this before pooling
    batch_size: int = 64
    g_learning_rate: float = 5e-4
    d_learning_rate: float = 5e-4
    best_of_k: int = 20  # samples of the variety loss
    l2_weight: float = 1.0  # weight of the variety loss against the adversarial loss
    # > 0: both losses are taken over a rollout of this many steps (``Generator.rollout``, as
    # the planner calls the generator) instead of one call of t_pred steps; 0: one call.
    rollout_steps: int = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            least_ok = 0 if f.name == "rollout_steps" else 1e-300
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= least_ok):
                bound = ">= 0" if least_ok == 0 else "> 0"
                raise ValueError(
                    f"SGANConfig.{f.name} must be a finite number {bound}, got {value!r}"
                )
            if f.type == "int" and not isinstance(value, int):
                raise ValueError(f"SGANConfig.{f.name} must be an integer, got {value!r}")
        if self.t_obs < 2:
            raise ValueError(f"SGANConfig.t_obs must be >= 2, got {self.t_obs!r}")
        if self.noise_dim >= self.decoder_h_dim:
            raise ValueError(
                f"SGANConfig.noise_dim ({self.noise_dim}) must be < decoder_h_dim "
                f"({self.decoder_h_dim})"
            )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> SGANConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"SGAN config: unknown fields {sorted(unknown)}")
        return cls(**values)


def _mlp(dims: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k in range(len(dims) - 1):
        layers.append(nn.Linear(dims[k], dims[k + 1]))
        if k < len(dims) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def flow_frame(obs: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(cos, sin) (B,) of each scene's flow direction: the summed displacement of its agents."""
    disp = (obs[:, :, -1] - obs[:, :, 0]) * mask[..., None]
    total = disp.sum(dim=1)
    norm = torch.linalg.norm(total, dim=-1)
    still = norm < STILL
    c = torch.where(still, torch.ones_like(norm), total[:, 0] / norm.clamp_min(STILL))
    s = torch.where(still, torch.zeros_like(norm), total[:, 1] / norm.clamp_min(STILL))
    return c, s


def rotate(xy: torch.Tensor, c: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Rotate ``xy`` (B, ..., 2) by the angle whose (cos, sin) are ``c``, ``s`` (B,)."""
    shape = (-1,) + (1,) * (xy.dim() - 2)
    c, s = c.reshape(shape), s.reshape(shape)
    return torch.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], dim=-1)


class Generator(nn.Module):
    """Encoder, pooling module and noisy decoder (module docstring)."""

    def __init__(self, cfg: SGANConfig) -> None:
        super().__init__()
        self.cfg = cfg
        e, he, hd = cfg.embedding_dim, cfg.encoder_h_dim, cfg.decoder_h_dim
        self.enc_embed = nn.Linear(2, e)
        self.encoder = nn.LSTM(e, he, batch_first=True)
        self.pool_embed = nn.Linear(2, e)
        self.pool_mlp = _mlp([e + he, cfg.pool_hidden_dim, cfg.bottleneck_dim])
        self.context = _mlp([he + cfg.bottleneck_dim, cfg.mlp_dim, hd - cfg.noise_dim])
        self.dec_embed = nn.Linear(2, e)
        self.decoder = nn.LSTMCell(e, hd)
        self.to_disp = nn.Linear(hd, 2)

    def encode(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Context (B, A, decoder_h_dim - noise_dim) of scenes already in their frame."""
        b, a, t, _ = obs.shape
        disp = (obs[:, :, 1:] - obs[:, :, :-1]).reshape(b * a, t - 1, 2)
        _, (h, _) = self.encoder(self.enc_embed(disp))
        h = h[-1].reshape(b, a, -1)
        end = obs[:, :, -1]
        rel = (end[:, None, :, :] - end[:, :, None, :]) / self.cfg.pos_scale  # (B, i, j, 2)
        # pool_mlp's first layer on [pool_embed(rel), h_j], W1 [e(rel); h_j] + b1, evaluated as
        # (W1e We) rel + W1h h_j + (W1e be + b1): the same numbers without the (pairs x (e+h))
        # concatenation, which dominated a planning-time call.
        first, rest = self.pool_mlp[0], self.pool_mlp[1:]
        e = self.cfg.embedding_dim
        w_e, w_h = first.weight[:, :e], first.weight[:, e:]
        w_rel = w_e @ self.pool_embed.weight
        b_rel = w_e @ self.pool_embed.bias + first.bias
        pre = torch.nn.functional.linear(rel, w_rel, b_rel) + (h @ w_h.T)[:, None, :, :]
        pooled = rest(pre)
        if not bool(mask.all()):
            pooled = pooled.masked_fill(~mask[:, None, :, None], float("-inf"))
        pooled = pooled.max(dim=2).values
        if not bool(mask.all()):
            pooled = pooled.masked_fill(~mask[..., None], 0.0)
        return self.context(torch.cat([h, pooled], dim=-1))

    def decode(
        self, context: torch.Tensor, last_disp: torch.Tensor, noise: torch.Tensor, steps: int
    ) -> torch.Tensor:
        """Displacements (B, A, steps, 2) from the context, the last observed displacement and z."""
        b, a, _ = context.shape
        h = torch.cat([context, noise], dim=-1).reshape(b * a, -1)
        c = torch.zeros_like(h)
        d = last_disp.reshape(b * a, 2)
        out = []
        for _ in range(steps):
            h, c = self.decoder(self.dec_embed(d), (h, c))
            d = self.to_disp(h)
            out.append(d)
        return torch.stack(out, dim=1).reshape(b, a, steps, 2)

    def forward(
        self,
        obs: torch.Tensor,
        mask: torch.Tensor,
        noise: torch.Tensor | None = None,
        steps: int | None = None,
        heading: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Predicted centres (B, A, steps, 2) in the input frame; ``noise`` (B, A, noise_dim),
        zero when not given."""
        if noise is None:
            noise = torch.zeros(*mask.shape, self.cfg.noise_dim, dtype=obs.dtype, device=obs.device)
        return self.sample(obs, mask, noise[None], steps, heading)[0]

    def sample(
        self,
        obs: torch.Tensor,
        mask: torch.Tensor,
        noise: torch.Tensor,
        steps: int | None = None,
        heading: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """K predictions (K, B, A, steps, 2) for noises (K, B, A, noise_dim), encoding once."""
        steps = steps or self.cfg.t_pred
        if heading is None:
            c, s = flow_frame(obs, mask)
        else:
            c, s = torch.cos(heading).to(obs.dtype), torch.sin(heading).to(obs.dtype)
        w = mask[..., None].to(obs.dtype)
        origin = (obs[:, :, -1] * w).sum(dim=1) / w.sum(dim=1).clamp_min(1.0)  # (B, 2)
        local = rotate(obs - origin[:, None, None], c, -s)  # one rigid motion per scene
        ctx = self.encode(local, mask)
        k, b, a = noise.shape[:3]
        disp = self.decode(
            ctx.repeat(k, 1, 1),
            (local[:, :, -1] - local[:, :, -2]).repeat(k, 1, 1),
            noise.reshape(k * b, a, -1),
            steps,
        ).reshape(k, b, a, steps, 2)
        pred = local[None, :, :, -1:] + torch.cumsum(disp, dim=3)
        c, s = c.repeat(k), s.repeat(k)
        out = rotate(pred.reshape(k * b, a * steps, 2), c, s).reshape(k, b, a, steps, 2)
        return out + origin[None, :, None, None]

    def rollout(
        self,
        obs: torch.Tensor,
        mask: torch.Tensor,
        steps: int,
        known: torch.Tensor | None = None,
        known_future: torch.Tensor | None = None,
        noise: torch.Tensor | None = None,
        heading: torch.Tensor | None = None,
        call_steps: int = PLANNING_CALL_STEPS,
    ) -> torch.Tensor:
        """Centres (B, A, steps, 2) predicted as ``SGANPredictor`` predicts them for the planner.

        Calls of ``call_steps`` steps at steps 0, call_steps, ...: each on the last ``t_obs``
        centres of every agent, ``obs`` (B, A, >= t_obs, 2) followed by what is known of the
        steps so far.  Agents flagged ``known`` (B, A) (the ego) follow ``known_future``
        (B, A, >= steps, 2), their plan; the others' predictions are fed back.  Differentiable.
        ``noise`` (B, A, noise_dim), zero when not given, is each agent's z in every call.
        """
        t = self.cfg.t_obs
        hist = obs[:, :, -t:]
        out: list[torch.Tensor] = []
        done = 0
        while done < steps:
            n = min(call_steps, steps - done)
            pred = self(hist[:, :, -t:], mask, noise, steps=n, heading=heading)
            if known is not None:
                pred = torch.where(
                    known[..., None, None], known_future[:, :, done : done + n], pred
                )
            out.append(pred)
            hist = torch.cat([hist, pred], dim=2)
            done += n
        return torch.cat(out, dim=2)


class Discriminator(nn.Module):
    """LSTM over a whole trajectory's displacements + MLP classifier: one logit per agent."""

    def __init__(self, cfg: SGANConfig) -> None:
        super().__init__()
        self.embed = nn.Linear(2, cfg.embedding_dim)
        self.encoder = nn.LSTM(cfg.embedding_dim, cfg.disc_h_dim, batch_first=True)
        self.classifier = _mlp([cfg.disc_h_dim, cfg.mlp_dim, 1])

    def forward(self, traj: torch.Tensor) -> torch.Tensor:
        """Logits (N,) of trajectories ``traj`` (N, T, 2) [m], any frame."""
        _, (h, _) = self.encoder(self.embed(traj[:, 1:] - traj[:, :-1]))
        return self.classifier(h[-1])[:, 0]


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or made for another configuration."""


def save_checkpoint(path: Path, cfg: SGANConfig, generator: Generator, **extra) -> None:
    """Write ``generator`` with its config (and ``extra`` entries) atomically to ``path``, never
    through a link (:func:`nnmpc.safe_write.write_own`)."""
    from nnmpc.safe_write import write_own

    buf = io.BytesIO()
    torch.save({"config": cfg.to_dict(), "generator": generator.state_dict(), **extra}, buf)
    write_own(path, buf.getvalue())


def model_path(model: Path | str) -> Path:
    """The file of ``model``: a shipped checkpoint's short name (``MODELS``) or a path."""
    return MODELS.get(str(model), Path(model))


def read_checkpoint(path: Path | str, device: str | torch.device = "cpu") -> dict:
    """The checkpoint dictionary at ``path`` (a file, or a name of ``MODELS``);
    ``CheckpointError`` naming the problem otherwise."""
    path = model_path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        with warnings.catch_warnings():  # torch warns about pickle protocols before refusing
            warnings.simplefilter("ignore")
            ckpt = torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as exc:
        # weights_only: anything but tensors and plain containers is refused unexecuted
        lines = [ln.strip() for ln in str(exc).splitlines() if "GLOBAL" in ln or "global" in ln]
        what = f" ({lines[0].rstrip('.')})" if lines else ""
        raise CheckpointError(
            f"checkpoint {str(path)!r} holds more than tensors and plain data{what}; "
            "refused without running any of it"
        ) from None
    except Exception as exc:  # torch raises several types for a corrupt file
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"checkpoint {str(path)!r} is unreadable: {first}") from None
    if not isinstance(ckpt, dict) or "config" not in ckpt or "generator" not in ckpt:
        raise CheckpointError(f"checkpoint {str(path)!r} holds no Social-GAN generator")
    return ckpt


def load_generator(
    path: Path | str, device: str | torch.device = "cpu"
) -> tuple[Generator, SGANConfig, dict]:
    """(generator in eval mode, its config, the whole checkpoint) from ``path`` (a name ok)."""
    ckpt = read_checkpoint(path, device)
    try:
        cfg = SGANConfig.from_dict(ckpt["config"])
        gen = Generator(cfg).to(device)
        gen.load_state_dict(ckpt["generator"])
    except (ValueError, TypeError, RuntimeError) as exc:
        raise CheckpointError(
            f"checkpoint {str(path)!r} does not match its config: {exc}"
        ) from None
    bad = [
        n for n, t in gen.state_dict().items() if t.is_floating_point() and not t.isfinite().all()
    ]
    if bad:
        raise CheckpointError(f"checkpoint {str(path)!r} has non-finite weights in {bad[0]}")
    gen.eval()
    return gen, cfg, ckpt


def resolve_device(name: str) -> torch.device:
    """``torch.device(name)`` of a device that computes here: "cpu", or "cuda[:N]" when CUDA
    is present; ``ValueError`` otherwise (a "meta" device, say, holds no data, and every
    prediction on it would fail)."""
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} asked for, but CUDA is not available here")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ValueError(f"unknown torch device {name!r}") from None
    if device.type not in ("cpu", "cuda") or (
        device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count()
    ):
        raise ValueError(f"torch device {name!r} cannot run the Social-GAN here; use cpu or cuda")
    return device


def _product(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``a @ w`` for float32 matrices (n, k) @ (k, m): torch's GEMM above ``TORCH_GEMM``."""
    if a.shape[0] * w.shape[0] * w.shape[1] < TORCH_GEMM:
        return a @ w
    return torch.from_numpy(np.ascontiguousarray(a)).mm(torch.from_numpy(w)).numpy()


class PlanningGenerator:
    """The generator's forward pass at planning time (z = 0), in numpy.

    The same equations as ``Generator.sample`` with zero noise and all agents real, on the
    generator's float32 weights; only the summation order of the products differs, so that
    predictions agree to about 1e-5 m (``tests/test_sgan_rollout.py``).  Why: the networks are
    small and a planning call is a few hundred tiny operations, where torch's per-operation cost
    (about 10 us; 0.6 ms for the encoder's LSTM alone) is most of the time.  On one core a call
    of 18 scenes of 7 agents with nothing shared takes about 0.8 ms here against 1.4 ms in torch,
    and less where scenes or histories are shared.  Rows ``first:`` of a scene are the agents
    whose prediction is asked for (the ego, row 0, only conditions the others), and each
    distinct scene of a batch is computed once.
    """

    def __init__(self, generator: Generator) -> None:
        cfg = generator.cfg
        self.cfg = cfg
        g = generator

        def w(t: torch.Tensor) -> np.ndarray:
            return t.detach().cpu().double().numpy()

        def f32(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a, dtype=np.float32)

        def lstm(embed: nn.Linear, w_ih, w_hh, b_ih, b_hh) -> tuple[np.ndarray, ...]:
            # Gates reordered (i, f, o | g) and the rows of i, f, o halved, so that one tanh
            # covers all four: sigmoid(x) = (tanh(x / 2) + 1) / 2.  The input's embedding is
            # folded into the input weights: W_i (W_e x + b_e) + b.
            h = w_hh.shape[1]
            order = np.r_[0 : 2 * h, 3 * h : 4 * h, 2 * h : 3 * h]
            scale = np.r_[np.full(3 * h, 0.5), np.ones(h)][:, None]
            wi, wh = w(w_ih)[order] * scale, w(w_hh)[order] * scale
            b = (w(b_ih) + w(b_hh))[order] * scale[:, 0]
            return (f32((wi @ w(embed.weight)).T), f32(wh.T), f32(wi @ w(embed.bias) + b))

        self.enc = lstm(g.enc_embed, g.encoder.weight_ih_l0, g.encoder.weight_hh_l0,
                        g.encoder.bias_ih_l0, g.encoder.bias_hh_l0)  # fmt: skip
        self.dec = lstm(g.dec_embed, g.decoder.weight_ih, g.decoder.weight_hh,
                        g.decoder.bias_ih, g.decoder.bias_hh)  # fmt: skip
        first, second = g.pool_mlp[0], g.pool_mlp[2]
        e = cfg.embedding_dim
        w_e, w_h = w(first.weight)[:, :e], w(first.weight)[:, e:]
        # The pair (i, j) enters as W (x_j - x_i) / pos_scale + W_h h_j + b: per agent terms.
        self.pool_pos_w = f32((w_e @ w(g.pool_embed.weight)).T / cfg.pos_scale)
        self.pool_b = f32(w_e @ w(g.pool_embed.bias) + w(first.bias))
        self.pool_h_w = f32(w_h.T)
        self.pool_out_w, self.pool_out_b = f32(w(second.weight).T), f32(w(second.bias))
        self.ctx = [
            (f32(w(m.weight).T), f32(w(m.bias))) for m in g.context if isinstance(m, nn.Linear)
        ]
        self.out_w, self.out_b = f32(w(g.to_disp.weight).T), f32(w(g.to_disp.bias))

    @staticmethod
    def _cell(pre: np.ndarray, h: np.ndarray, c: np.ndarray, w_h: np.ndarray):
        """One LSTM step from the input's gate terms ``pre`` (N, 4H), gates (i, f, o | g) with
        i, f, o at half scale (see ``lstm`` in ``__init__``)."""
        t = np.tanh(pre + h @ w_h)
        n = h.shape[1]
        sig = 0.5 * t[:, : 3 * n] + 0.5
        c = sig[:, n : 2 * n] * c + sig[:, :n] * t[:, 3 * n :]
        return sig[:, 2 * n :] * np.tanh(c), c

    @staticmethod
    def _turn(v: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Vectors ``v`` (B, ..., 2) rotated by minus the angle whose (cos, sin) are ``c``,
        ``s`` (B, 1, 1): into the frame of that angle (``s`` negated: back out of it)."""
        out = np.empty(v.shape, dtype=np.result_type(v, c, s))
        x, y = v[..., 0], v[..., 1]
        out[..., 0] = c * x + s * y
        out[..., 1] = c * y - s * x
        return out

    def _encode(self, disp: np.ndarray) -> np.ndarray:
        """Encoder states (B, A, H) of displacement sequences ``disp`` (B, A, t - 1, 2).  An
        agent whose history is the same in every scene (the planner's candidates differ only in
        the ego's plan until the predictions react to it) is encoded once."""
        b, a, n_steps, _ = disp.shape
        same = (disp == disp[:1]).all(axis=(0, 2, 3)) if b > 1 else np.zeros(a, dtype=bool)
        if not same.any():
            return self._lstm(disp.reshape(b * a, n_steps, 2)).reshape(b, a, -1)
        diff = ~same
        n_diff = int(diff.sum()) * b
        enc = self._lstm(np.concatenate([disp[:, diff].reshape(n_diff, n_steps, 2), disp[0, same]]))
        h = np.empty((b, a, enc.shape[1]), dtype=np.float32)
        h[:, diff] = enc[:n_diff].reshape(b, -1, enc.shape[1])
        h[:, same] = enc[n_diff:]
        return h

    def _lstm(self, disp: np.ndarray) -> np.ndarray:
        """Encoder states (N, H) of displacement sequences ``disp`` (N, t - 1, 2)."""
        w_x, w_hh, b_x = self.enc
        pre = disp @ w_x + b_x  # every step's input term in one product
        h = np.zeros((len(disp), w_hh.shape[0]), dtype=np.float32)
        cell = np.zeros_like(h)
        for k in range(disp.shape[1]):
            h, cell = self._cell(pre[:, k], h, cell, w_hh)
        return h

    def _pool(self, last: np.ndarray, h: np.ndarray, first: int) -> np.ndarray:
        """Pooled context (B, A - first, bottleneck) of rows ``first:``, from the agents' local
        last positions ``last`` (B, A, 2) [m] and encoder states ``h`` (B, A, H).

        P_i = max_j W2 relu(W (x_j - x_i) / pos_scale + W_h h_j + b) + b2 (``__init__`` folds
        the embedding into W).  A pair of agents that are alike in every scene (same position
        and state: the candidates differ only in the ego) is computed once.
        """
        b, a = last.shape[:2]
        p_dim = self.pool_pos_w.shape[1]
        pos = (last.reshape(-1, 2) @ self.pool_pos_w).reshape(b, a, p_dim)
        src = pos + (h.reshape(b * a, -1) @ self.pool_h_w).reshape(b, a, p_dim)
        alike = np.zeros(a, dtype=bool)
        if b > 1:
            alike = (last == last[:1]).all(axis=(0, 2)) & (h == h[:1]).all(axis=(0, 2))
        rows = np.arange(first, a)

        def pooled(src_j: np.ndarray, pos_i: np.ndarray) -> np.ndarray:
            # (..., J, P) sources and (..., I, P) rows -> (..., I, bottleneck), max over J
            pair = src_j[..., None, :, :] - pos_i[..., :, None, :] + self.pool_b
            np.maximum(pair, 0.0, out=pair)
            out = _product(pair.reshape(-1, p_dim), self.pool_out_w)
            return out.reshape(*pair.shape[:-1], -1).max(axis=-2)

        if not alike[first:].any():
            return pooled(src, pos[:, first:]) + self.pool_out_b
        out = np.empty((b, a - first, self.pool_out_w.shape[1]), dtype=np.float32)
        r_alike, r_other = rows[alike[first:]], rows[~alike[first:]]
        # rows alike in every scene: over the alike columns once, the others per scene
        shared = pooled(src[0, alike], pos[0, r_alike])  # (I, bottleneck)
        if alike.all():
            out[:] = shared
        else:
            part = pooled(src[:, ~alike], pos[:, r_alike])  # (B, I, bottleneck)
            out[:, r_alike - first] = np.maximum(part, shared)
        if len(r_other):
            out[:, r_other - first] = pooled(src, pos[:, r_other])
        return out + self.pool_out_b

    def __call__(
        self, obs: np.ndarray, heading: float | None, steps: int, first: int = 0
    ) -> np.ndarray:
        """Centres (B, A - first, steps, 2) [m] predicted for scenes ``obs`` (B, A, t_obs, 2) [m],
        turned into the road's frame ``heading`` [rad] (the flow's frame when None)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[0] > 1:
            # Candidates whose plans agree so far make equal scenes (a quarter of them in a
            # closed-loop run): each distinct scene once, the first of each kept in order so
            # that the shared origin (scene 0's) and every other input stay as they were.
            scene_of: dict[bytes, int] = {}
            inverse = [scene_of.setdefault(scene.tobytes(), len(scene_of)) for scene in obs]
            if len(scene_of) < len(obs):
                firsts = np.unique(inverse, return_index=True)[1]
                return self(obs[firsts], heading, steps, first)[inverse]
        b, a, t, _ = obs.shape
        if heading is None:
            total = (obs[:, :, -1] - obs[:, :, 0]).sum(axis=1)
            norm = np.linalg.norm(total, axis=-1)
            still = norm < STILL
            safe = np.maximum(norm, STILL)
            c = np.where(still, 1.0, total[:, 0] / safe).astype(np.float32)
            s = np.where(still, 0.0, total[:, 1] / safe).astype(np.float32)
        else:
            c = np.full(b, math.cos(heading), dtype=np.float32)
            s = np.full(b, math.sin(heading), dtype=np.float32)
        c4, s4 = c[:, None, None], s[:, None, None]
        origin = obs[:, :, -1].mean(axis=1)  # (B, 2)
        if b > 1 and np.abs(origin - origin[:1]).max() < SHARED_ORIGIN:
            # Candidate scenes around one ego: one origin, so that an agent alike in every
            # scene has the same local coordinates in each (the model is translation
            # invariant; the origin only keeps float32 coordinates small).
            origin = np.broadcast_to(origin[:1], origin.shape)
        local = self._turn(obs - origin[:, None, None], c4, s4)
        # (B, A, t - 1, 2), rotated as differences: no origin in them
        h = self._encode(self._turn(obs[:, :, 1:] - obs[:, :, :-1], c4, s4))
        z = np.concatenate([h[:, first:], self._pool(local[:, :, -1], h, first)], axis=-1)
        n = b * (a - first)
        z = z.reshape(n, -1)
        for k, (wk, bk) in enumerate(self.ctx):
            z = _product(z, wk) + bk
            if k < len(self.ctx) - 1:
                z = np.maximum(z, 0.0)
        w_x, w_hh, b_x = self.dec
        hd = np.concatenate([z, np.zeros((n, self.cfg.noise_dim), np.float32)], 1)
        cd = np.zeros_like(hd)
        d = (local[:, first:, -1] - local[:, first:, -2]).reshape(n, 2)
        at = local[:, first:, -1].reshape(n, 2)
        out = np.empty((n, steps, 2), dtype=np.float32)
        for k in range(steps):
            hd, cd = self._cell(d @ w_x + b_x, hd, cd, w_hh)
            d = hd @ self.out_w + self.out_b
            at = at + d
            out[:, k] = at
        out = out.reshape(b, a - first, steps, 2)
        return self._turn(out, c4, -s4) + origin[:, None, None]


class SGANPredictor(Predictor):
    """The Social-GAN as the NNMPC's predictor: one generator call per ``t_pred`` horizon steps.

    A call predicts ``t_pred`` (2) steps, as the network does; the next ``predict_next`` whose
    agent histories end exactly where that call's first step put them is answered from its
    second step, without a call.  So 8 horizon steps take 4 calls; the second step of each pair
    is conditioned on the ego's planned positions up to the first (``two_step=False``: one
    call per step, every step conditioned).

    Each candidate is one scene: the ego (its past and planned centres) and the ``max_agents``
    first tracked vehicles (the planner orders them nearest first), C scenes in one batch; the
    vehicles beyond them, too far to interact, are predicted by constant velocity.  Scenes are
    turned into the road's frame, ``road_heading`` (the planner's, every call).  The decoder
    noise is z = 0, the centre of its distribution, so that a plan is deterministic.
    Non-finite histories make that call fall back to constant velocity; ``fallbacks`` counts
    such calls.  ``ego=None`` (``training eval``): the scene is the agents alone.  On the CPU
    the calls run through :class:`PlanningGenerator` (numpy; the same predictions to float32
    rounding), on another device through the torch generator.
    """

    name = "sgan"

    def __init__(
        self,
        model: Path | str = "default",
        dt: float = 0.3,
        device: str = "cpu",
        threads: int | None = 1,
        max_agents: int = 6,
        two_step: bool = True,
    ) -> None:
        self.generator, self.config, _ = load_generator(model, resolve_device(device))
        if abs(self.config.dt - dt) > 1e-9:
            raise ValueError(
                f"the Social-GAN was trained at dt = {self.config.dt} s, the planner asks {dt} s"
            )
        super().__init__(dt=self.config.dt, t_obs=self.config.t_obs)
        self.device = next(self.generator.parameters()).device
        # numpy on the CPU (``PlanningGenerator``: the same numbers, fewer overheads)
        self.forward = (
            PlanningGenerator(self.generator) if self.device.type == "cpu" else self._torch_forward
        )
        if threads is not None:  # one planner per process: one core, as in ``cosim bench``
            torch.set_num_threads(threads)
            # numpy's BLAS too: its threads spin on products this small, and with two batch
            # workers on two cores a run took 3x as long (4.7 s against 1.6 s).
            threadpool_limits(threads, user_api="blas")
        self._fallback = ConstantVelocityPredictor(dt=dt, t_obs=self.t_obs)
        self.fallbacks = 0
        if max_agents < 1:
            raise ValueError(f"SGANPredictor max_agents must be >= 1, got {max_agents!r}")
        self.max_agents = max_agents
        self.two_step = two_step and self.config.t_pred >= PLANNING_CALL_STEPS
        self.calls = 0  # generator calls, for benchmarks and tests
        self._cached: tuple[np.ndarray, np.ndarray] | None = None  # (first, second) step

    def _torch_forward(
        self, scene: np.ndarray, heading: float | None, steps: int, first: int
    ) -> np.ndarray:
        """``PlanningGenerator``'s call, by the torch generator on its device."""
        obs = torch.as_tensor(scene, dtype=torch.float32, device=self.device)
        mask = torch.ones(obs.shape[:2], dtype=torch.bool, device=self.device)
        head = None if heading is None else torch.full((obs.shape[0],), heading, device=self.device)
        with torch.inference_mode():
            return self.generator(obs, mask, steps=steps, heading=head)[:, first:].cpu().numpy()

    def predict_next(
        self, agents: np.ndarray, ego: np.ndarray | None, road_heading: float | None = None
    ) -> np.ndarray:
        out = self._fallback.predict_next(agents, ego)
        near = agents[:, : self.max_agents]
        cached, self._cached = self._cached, None
        if cached is not None and cached[0].shape == near[:, :, -1].shape:
            if np.array_equal(cached[0], near[:, :, -1]):
                out[:, : near.shape[1]] = cached[1]
                return out
        # (C, 1 + K, T, 2), the ego first; without an ego (evaluation), the K agents alone.
        scene = near if ego is None else np.concatenate([ego[:, None], near], axis=1)
        first = 0 if ego is None else 1
        if not np.isfinite(scene).all():
            self.fallbacks += 1
            return out
        steps = PLANNING_CALL_STEPS if self.two_step else 1
        pred = self.forward(scene, road_heading, steps, first)
        self.calls += 1
        out[:, : near.shape[1]] = pred[:, :, 0]
        if self.two_step:
            self._cached = (out[:, : near.shape[1]].copy(), pred[:, :, 1].astype(float))
        return out
