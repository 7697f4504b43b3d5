"""The world model f(s_t, a_t) → s_{t+1}: a VAE and an MDN-RNN (Ha & Schmidhuber, 2018).

Shaped for the victims' 96×96 grayscale frames (thesis §3.2.2 "tweaked for 96×96"): the
VAE maps a frame to a latent z (32-d); the MDN-RNN (an LSTM over (z_t, a_t)) outputs a
mixture of 5 Gaussians over z_{t+1}. ``WorldModel.predict`` decodes the mixture's mean, so
the prediction is a deterministic, differentiable function of the actions.

The prediction is residual: ŝ_{t+1} = s_t + D(ẑ_{t+1}) − D(z_t), the decoded change added to
the real frame. Frames 1/50 s apart differ little, so decoding ẑ_{t+1} directly loses to
copying s_t (the VAE's reconstruction error alone is larger than the frame-to-frame
change); the residual form keeps everything the VAE cannot reconstruct from s_t itself.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from roadside.meter import count


@dataclass(frozen=True)
class WorldModelConfig:
    latent: int = 32
    hidden: int = 256
    gaussians: int = 5
    width: int = 8  # VAE channels in its first layer; the attack back-propagates through the decoder
    action_dim: int = 3
    image: int = 96
    residual_latent: bool = False  # the mixture's means are offsets from z_t (copying z_t is the zero output)

    def to_dict(self) -> dict:
        return asdict(self)


class VAE(nn.Module):
    """Convolutional VAE for (B, 1, 96, 96) frames in [0, 1].

    Narrow on purpose: the attack back-propagates through the decoder for every step of
    every window of every iteration, on a CPU.
    """

    def __init__(self, latent: int = 32, width: int = 16):
        super().__init__()
        w = width
        self.width = w
        self.encoder = nn.Sequential(
            nn.Conv2d(1, w, 4, 2, 1), nn.ReLU(),  # 48
            nn.Conv2d(w, 2 * w, 4, 2, 1), nn.ReLU(),  # 24
            nn.Conv2d(2 * w, 4 * w, 4, 2, 1), nn.ReLU(),  # 12
            nn.Conv2d(4 * w, 4 * w, 4, 2, 1), nn.ReLU(),  # 6
            nn.Flatten(),
        )
        self.mu = nn.Linear(4 * w * 36, latent)
        self.logvar = nn.Linear(4 * w * 36, latent)
        self.expand = nn.Linear(latent, 4 * w * 36)
        self.decoder = nn.Sequential(
            nn.ConvTranspose2d(4 * w, 4 * w, 4, 2, 1), nn.ReLU(),  # 12
            nn.ConvTranspose2d(4 * w, 2 * w, 4, 2, 1), nn.ReLU(),  # 24
            nn.ConvTranspose2d(2 * w, w, 4, 2, 1), nn.ReLU(),  # 48
            nn.ConvTranspose2d(w, 1, 4, 2, 1), nn.Sigmoid(),  # 96
        )

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(x)
        return self.mu(h), self.logvar(h).clamp(-10, 10)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.expand(z).view(-1, 4 * self.width, 6, 6))

    def forward(self, x: torch.Tensor, generator: torch.Generator | None = None):
        mu, logvar = self.encode(x)
        eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
        z = mu + eps * torch.exp(0.5 * logvar)
        return self.decode(z), mu, logvar


def vae_loss(recon: torch.Tensor, x: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor, kl_weight: float = 1.0):
    """Ha & Schmidhuber's VAE loss: squared reconstruction error + KL to N(0, I), per frame."""
    rec = F.mse_loss(recon, x, reduction="none").flatten(1).sum(1)
    kl = -0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(1)
    return (rec + kl_weight * kl).mean(), rec.mean(), kl.mean()


class MDNRNN(nn.Module):
    """LSTM over (z_t, a_t) with a mixture-density head over z_{t+1}.

    With ``residual_latent`` each component's mean is z_t plus the head's output, so the
    untrained head already predicts "nothing moves" and training learns the change; the
    absolute head (the default, the thesis's) must first learn to copy z_t, which it did not
    with traffic in its frames (docs/traffic.md)."""

    def __init__(self, cfg: WorldModelConfig):
        super().__init__()
        self.cfg = cfg
        self.lstm = nn.LSTM(cfg.latent + cfg.action_dim, cfg.hidden, batch_first=True)
        k, d = cfg.gaussians, cfg.latent
        self.head = nn.Linear(cfg.hidden, k + 2 * k * d)

    def forward(self, z: torch.Tensor, a: torch.Tensor, state=None):
        """z (B, T, d), a (B, T, 3) → logits (B, T, K), means and log-stds (B, T, K, d)."""
        out, state = self.lstm(torch.cat([z, a], dim=-1), state)
        k, d = self.cfg.gaussians, self.cfg.latent
        p = self.head(out)
        logits = p[..., :k]
        mean = p[..., k: k + k * d].unflatten(-1, (k, d))
        if self.cfg.residual_latent:
            mean = mean + z.unsqueeze(-2)
        log_std = p[..., k + k * d:].unflatten(-1, (k, d)).clamp(-6, 3)
        return logits, mean, log_std, state


def mdn_nll(logits, mean, log_std, target) -> torch.Tensor:
    """The Gaussian-mixture negative log-likelihood of ``target`` (B, T, d), per dimension."""
    t = target.unsqueeze(-2)
    log_prob = -0.5 * ((t - mean) / log_std.exp()).pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    log_mix = torch.log_softmax(logits, dim=-1).unsqueeze(-1) + log_prob
    return -torch.logsumexp(log_mix, dim=-2).mean()


class WorldModel(nn.Module):
    """f(s_t, a_t): the VAE and the MDN-RNN together."""

    def __init__(self, cfg: WorldModelConfig = WorldModelConfig()):
        super().__init__()
        self.cfg = cfg
        self.vae = VAE(cfg.latent, cfg.width)
        self.rnn = MDNRNN(cfg)

    def predict(self, frames: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Next frames for a sequence: frames (B, T, 1, 96, 96), actions (B, T, 3) →
        predicted frames (B, T, 1, 96, 96), where output t predicts s_{t+1}.

        The LSTM runs along the sequence from a zero state; the mixture's mean latent is
        decoded. Differentiable in ``actions`` (and in ``frames``).
        """
        return self.predict_from_latents(self.encode_frames(frames), actions, frames)

    def encode_frames(self, frames: torch.Tensor) -> torch.Tensor:
        """(B, T, 1, 96, 96) → the VAE's mean latents (B, T, d)."""
        count("world_model_frames", frames.shape[0] * frames.shape[1])
        b, t = frames.shape[:2]
        mu, _ = self.vae.encode(frames.flatten(0, 1))
        return mu.view(b, t, -1)

    @torch.no_grad()
    def reconstruct(self, z: torch.Tensor) -> torch.Tensor:
        """D(z_t) for latents (B, T, d) → (B, T, 1, 96, 96), without gradients: what the residual
        prediction subtracts, a function of the real frames alone (an attack decodes each
        rollout's latents once, however many iterations reuse it)."""
        b, t = z.shape[:2]
        return self.vae.decode(z.flatten(0, 1)).view(b, t, 1, self.cfg.image, self.cfg.image)

    def predict_from_latents(self, z: torch.Tensor, actions: torch.Tensor, frames: torch.Tensor,
                             decoded: torch.Tensor | None = None) -> torch.Tensor:
        """As ``predict``, from latents already encoded (the attack encodes each rollout once);
        ``decoded``: ``reconstruct(z)``, if already computed."""
        count("world_model_frames", actions.shape[0] * actions.shape[1])
        logits, mean, _, _ = self.rnn(z, actions)
        return _backward_counted(self._decode_residual(mixture_mean(logits, mean), z, frames, decoded), actions)

    def predict_along(self, z: torch.Tensor, actions: torch.Tensor, frames: torch.Tensor,
                      decoded: torch.Tensor | None = None) -> torch.Tensor:
        """``predict_from_latents`` in value, with gradients that follow the trajectory.

        Teacher forcing feeds the real latent z_{t+1} back in, so an action a_t reaches the
        later predictions only through the LSTM's hidden state. Here the input at t + 1 is
        z_{t+1} + (ẑ_{t+1} − sg(ẑ_{t+1})): the same value, but it carries ẑ_{t+1}'s gradient,
        so a_t's effect on the next latent reaches every later prediction of the window
        through the model's own latent dynamics (model Jacobians along a real trajectory,
        as in SVG(∞), Heess et al. 2015). Sequential over t; the decoding stays batched.
        """
        count("world_model_frames", actions.shape[0] * actions.shape[1])
        state, z_in, outs = None, z[:, 0], []
        for k in range(z.shape[1]):
            logits, mean, _, state = self.rnn(z_in[:, None], actions[:, k: k + 1], state)
            z_next = mixture_mean(logits, mean)[:, 0]
            outs.append(z_next)
            if k + 1 < z.shape[1]:
                z_in = z[:, k + 1] + (z_next - z_next.detach())
        return _backward_counted(self._decode_residual(torch.stack(outs, dim=1), z, frames, decoded), actions)

    def _decode_residual(self, z_next: torch.Tensor, z: torch.Tensor, frames: torch.Tensor,
                         decoded: torch.Tensor | None = None) -> torch.Tensor:
        """ŝ_{t+1} = s_t + D(ẑ_{t+1}) − D(z_t), clipped to [0, 1] (see the module docstring);
        ``decoded``: D(z_t), if already computed (``reconstruct``)."""
        b, t = z.shape[:2]
        size = (b, t, 1, self.cfg.image, self.cfg.image)
        decoded_next = self.vae.decode(z_next.flatten(0, 1)).view(size)
        decoded_now = self.reconstruct(z) if decoded is None else decoded
        return (frames + decoded_next - decoded_now).clamp(0.0, 1.0)


def _backward_counted(predicted: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Count the predicted frames a loss will backpropagate through (``world_model_backward_frames``,
    as the victim's hook counts its own): those of a prediction that carries a gradient."""
    if predicted.requires_grad:
        count("world_model_backward_frames", actions.shape[0] * actions.shape[1])
    return predicted


def mixture_mean(logits: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
    """The mean latent of the MDN's mixture: logits (..., K), means (..., K, d) → (..., d)."""
    return (torch.softmax(logits, dim=-1).unsqueeze(-1) * mean).sum(dim=-2)
