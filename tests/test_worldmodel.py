"""The world model f: shapes, gradients, the losses against torch.distributions, the shipped
weights (checksum, quality on fresh rollouts), and the training script (seeded, resumable)."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil

import numpy as np
import pytest
import torch

from roadside.attacks.worldmodel.models import MDNRNN, VAE, WorldModel, WorldModelConfig, mdn_nll, vae_loss


def test_shapes_of_the_vae_the_mdn_rnn_and_f():
    cfg = WorldModelConfig()
    wm = WorldModel(cfg).eval()
    x = torch.rand(6, 1, 96, 96)
    recon, mu, logvar = wm.vae(x, generator=torch.Generator().manual_seed(0))
    assert recon.shape == x.shape and mu.shape == logvar.shape == (6, cfg.latent)
    assert 0.0 <= float(recon.detach().min()) and float(recon.detach().max()) <= 1.0
    logits, mean, log_std, _ = wm.rnn(torch.randn(2, 3, cfg.latent), torch.rand(2, 3, 3))
    assert logits.shape == (2, 3, cfg.gaussians)
    assert mean.shape == log_std.shape == (2, 3, cfg.gaussians, cfg.latent)
    pred = wm.predict(torch.rand(2, 3, 1, 96, 96), torch.rand(2, 3, 3))
    assert pred.shape == (2, 3, 1, 96, 96)


def test_a_residual_latent_head_at_zero_copies_the_last_frame_and_otherwise_adds_z_t():
    """``residual_latent``: component means are z_t + the head's output, so a head that outputs
    zero predicts z_{t+1} = z_t, whose decoded residual is nothing: ŝ_{t+1} = s_t."""
    torch.manual_seed(0)
    wm = WorldModel(WorldModelConfig(width=4, residual_latent=True)).eval()
    frames, actions = torch.rand(2, 3, 1, 96, 96), torch.rand(2, 3, 3)
    with torch.no_grad():
        z = torch.randn(2, 3, wm.cfg.latent)
        absolute = MDNRNN(WorldModelConfig(width=4))
        absolute.load_state_dict(wm.rnn.state_dict())  # the same weights, the thesis's absolute head
        assert torch.allclose(wm.rnn(z, actions)[1], absolute(z, actions)[1] + z[:, :, None, :])
        wm.rnn.head.weight.zero_()
        wm.rnn.head.bias.zero_()
        assert torch.allclose(wm.predict(frames, actions), frames, atol=1e-6)  # the mixture weights sum to 1 in floats


def test_prediction_is_differentiable_in_the_actions_only_through_later_steps():
    wm = WorldModel().eval()
    frames = torch.rand(1, 5, 1, 96, 96)
    actions = torch.rand(1, 5, 3, requires_grad=True)
    pred = wm.predict(frames, actions)
    pred[0, 2].sum().backward()  # ŝ_3 depends on a_0 … a_2, not on a_3, a_4
    g = actions.grad[0]
    assert torch.isfinite(g).all()
    assert g[:3].abs().sum() > 0
    assert g[3:].abs().sum() == 0


def test_predict_along_has_the_values_of_teacher_forcing_and_the_trajectory_jacobian():
    """Values: those of ``predict_from_latents``. Gradients: those of an independent map, in
    float64, where the LSTM's input at t + 1 is z_{t+1} + ẑ_{t+1}(a) − ẑ_{t+1}(a₀), by central
    finite differences at a₀ (where that map's value is the teacher-forced one)."""
    from roadside.attacks.worldmodel.models import mixture_mean

    torch.manual_seed(3)
    wm = WorldModel(WorldModelConfig(width=4)).double().eval()
    t = 4
    frames = torch.rand(1, t, 1, 96, 96, dtype=torch.float64) * 0.5 + 0.25
    z = wm.encode_frames(frames).detach()
    a0 = torch.rand(1, t, 3, dtype=torch.float64)
    with torch.no_grad():
        teacher_forced = wm.predict_from_latents(z, a0, frames)
        offsets = mixture_mean(*wm.rnn(z, a0)[:2])  # ẑ_{t+1}(a₀)

    def independent(a):
        state, z_in, latents = None, z[:, 0], []
        for k in range(t):
            logits, mean, _, state = wm.rnn(z_in[:, None], a[:, k: k + 1], state)
            latents.append(mixture_mean(logits, mean)[:, 0])
            if k + 1 < t:
                z_in = z[:, k + 1] + latents[-1] - offsets[:, k]
        decoded = wm.vae.decode(torch.stack(latents, 1)[0]) - wm.vae.decode(z[0])
        return (frames[0] + decoded).clamp(0, 1)

    weights = torch.rand(t, 1, 96, 96, dtype=torch.float64)
    a = a0.clone().requires_grad_(True)
    along = wm.predict_along(z, a, frames)
    assert torch.allclose(along, teacher_forced, atol=1e-12)
    (along[0] * weights).sum().backward()
    h, fd = 1e-5, torch.zeros_like(a0)
    with torch.no_grad():
        for k in range(t):
            for j in range(3):
                e = torch.zeros_like(a0)
                e[0, k, j] = h
                fd[0, k, j] = ((independent(a0 + e) - independent(a0 - e)) * weights).sum() / (2 * h)
    assert torch.allclose(a.grad, fd, rtol=1e-3, atol=1e-9)
    teacher = a0.clone().requires_grad_(True)
    (wm.predict_from_latents(z, teacher, frames)[0] * weights).sum().backward()
    assert not torch.allclose(teacher.grad, fd, rtol=1e-2)  # teacher forcing drops that path


def test_mdn_nll_equals_the_mixture_log_likelihood_of_torch_distributions():
    torch.manual_seed(0)
    b, t, k, d = 2, 4, 5, 3
    logits, mean, log_std = torch.randn(b, t, k), torch.randn(b, t, k, d), torch.randn(b, t, k, d) * 0.3
    target = torch.randn(b, t, d)
    mixture = torch.distributions.Categorical(logits=logits.unsqueeze(-2).expand(b, t, d, k))
    comp = torch.distributions.Normal(mean.transpose(-1, -2), log_std.exp().transpose(-1, -2))
    per_dim = torch.distributions.MixtureSameFamily(mixture, comp).log_prob(target)  # (b, t, d)
    assert float(mdn_nll(logits, mean, log_std, target)) == pytest.approx(-float(per_dim.mean()), rel=1e-5)


def test_vae_loss_is_squared_error_plus_the_closed_form_kl():
    torch.manual_seed(1)
    x, recon = torch.rand(3, 1, 96, 96), torch.rand(3, 1, 96, 96)
    mu, logvar = torch.randn(3, 8), torch.randn(3, 8) * 0.5
    total, rec, kl = vae_loss(recon, x, mu, logvar, kl_weight=0.5)
    q = torch.distributions.Normal(mu, (0.5 * logvar).exp())
    p = torch.distributions.Normal(torch.zeros_like(mu), torch.ones_like(mu))
    expected_kl = torch.distributions.kl_divergence(q, p).sum(1).mean()
    assert float(rec) == pytest.approx(float(((recon - x) ** 2).flatten(1).sum(1).mean()), rel=1e-5)
    assert float(kl) == pytest.approx(float(expected_kl), rel=1e-5)
    assert float(total) == pytest.approx(float(rec) + 0.5 * float(kl), rel=1e-5)


def test_vae_encoder_and_decoder_are_mirror_images_in_size():
    vae = VAE(latent=4, width=2)
    assert vae.decode(torch.zeros(1, 4)).shape == (1, 1, 96, 96)
    assert MDNRNN(WorldModelConfig(latent=4, hidden=8, gaussians=2)).head.out_features == 2 + 2 * 2 * 4


# --- the shipped weights ---------------------------------------------------------------

# Every shipped world model must beat copying the last frame; a model known to fall short would
# be listed here (a strict xfail, red the day it passes). None is now: the traffic model that did
# (0.003648 against 0.003543 on these rollouts) was replaced on 2026-12-23 (docs/traffic.md).
KNOWN_SHORT: dict[str, str] = {}


def _shipped():
    from roadside.attacks.worldmodel import list_world_models

    return [pytest.param(f, marks=pytest.mark.xfail(reason=KNOWN_SHORT[f], strict=True)) if f in KNOWN_SHORT else f
            for f in list_world_models()]


@pytest.mark.parametrize("family", _shipped())
def test_shipped_world_model_beats_copying_the_last_frame_on_fresh_rollouts(family):
    """Rollouts from jitter seeds the training never drew, at every action-noise level of
    Algorithm 1, around two of the starts the model was trained from (a family without
    hand-placed scenarios: its mined suite's instances, as ``train.starts_of`` picks them).

    ``collect`` drives each start once unjittered and without noise before it cycles the noise
    levels; those first rollouts are dropped (they are the training's own first rollouts)."""
    from roadside.attacks.worldmodel import load_world_model
    from roadside.attacks.worldmodel.collect import NOISE_LEVELS, collect
    from roadside.attacks.worldmodel.train import Args, starts_of
    from roadside.baselines import load_victim

    index = json.loads(_index_path().read_text())[family]
    scenarios = starts_of(Args(family=family, victim=index["victim"], suite=index["args"].get("suite", "")))
    assert scenarios, "no start to roll out from: the test would measure nothing"
    starts = scenarios[:2]
    data = collect(starts, load_victim(index["victim"]), rollouts=len(starts) * (1 + len(NOISE_LEVELS)), length=40,
                   seed=987_654, progress=False)
    assert np.allclose(sorted(set(data.noise[len(starts):].tolist())), sorted(NOISE_LEVELS))  # stored as float32
    wm = load_world_model(family)
    f = torch.from_numpy(data.frames[len(starts):]).float()[:, :, None] / 255.0
    with torch.no_grad():
        pred = wm.predict(f[:, :-1], torch.from_numpy(data.actions[len(starts):]))
    one_step = float(((pred - f[:, 1:]) ** 2).mean())
    copy_last = float(((f[:, :-1] - f[:, 1:]) ** 2).mean())
    print(f"{family}: one-step MSE {one_step:.6f} vs copy-the-last-frame {copy_last:.6f}")
    assert one_step < copy_last
    assert (_index_path().parent / index["file"]).stat().st_size <= 20 * 2**20


def _index_path():
    from roadside.attacks.worldmodel.load import INDEX

    return INDEX


def test_altered_or_missing_weights_fail_with_the_path(tmp_path):
    from roadside.attacks.worldmodel import list_world_models, load_world_model

    families = list_world_models()
    if not families:
        pytest.skip("no world model shipped")
    index = json.loads(_index_path().read_text())
    entry = index[families[0]]
    shutil.copy(_index_path(), tmp_path / "index.json")
    weights = tmp_path / entry["file"]
    shutil.copy(_index_path().parent / entry["file"], weights)
    assert isinstance(load_world_model(families[0], tmp_path), WorldModel)
    with open(weights, "r+b") as fh:
        fh.seek(100)
        byte = fh.read(1)
        fh.seek(100)
        fh.write(bytes([byte[0] ^ 0xFF]))
    with pytest.raises(ValueError, match=f"checksum mismatch for world model .*: {weights} has sha256"):
        load_world_model(families[0], tmp_path)
    weights.unlink()
    with pytest.raises(FileNotFoundError, match=str(weights)):
        load_world_model(families[0], tmp_path)
    with pytest.raises(KeyError, match="available: "):
        load_world_model("no-such-family", tmp_path)


# --- the training script ---------------------------------------------------------------

def test_training_is_seeded_logged_and_resumable(tmp_path):
    from roadside.attacks.worldmodel import load_world_model
    from roadside.attacks.worldmodel.train import Args, main

    def args(out):
        return Args(family="carracing", victim="carracing-ppo-bc", rollouts=3, length=6, held_out=1,
                    vae_epochs=1, rnn_epochs=1, seed=3, threads=1, out=str(out))

    shipped = _index_path().read_bytes()
    first = main(args(tmp_path / "a" / "carracing.pt"))
    again = main(args(tmp_path / "a" / "carracing.pt"))  # resumes: data and VAE from the first run
    other = main(args(tmp_path / "b" / "carracing.pt"))  # a fresh run with the same seed
    assert _index_path().read_bytes() == shipped  # a run elsewhere leaves the shipped index alone
    assert first["resumed_stages"] == [] and again["resumed_stages"] == ["data", "vae"]
    assert first["sha256"] == other["sha256"]  # the same seed, bit-identical weights
    assert (tmp_path / "a" / "carracing.work" / "train.log").read_text().count("quality on held-out") == 2
    wm = load_world_model("carracing", tmp_path / "a")
    assert all(math.isfinite(v) for v in first["quality"].values())
    assert np.isfinite(wm.predict(torch.rand(1, 2, 1, 96, 96), torch.rand(1, 2, 3)).detach().numpy()).all()


def test_each_shipped_index_entry_names_the_command_that_trains_it_again():
    """The recorded command, parsed, gives the recorded arguments (all but ``--out``): a model
    trained with more rollouts or epochs than the defaults says so in its command."""
    import shlex

    from roadside.attacks.worldmodel.train import Args
    from roadside.cli_args import parse_dataclass

    for family, entry in json.loads(_index_path().read_text()).items():
        words = shlex.split(entry["command"])
        assert words[:3] == ["python", "-m", "roadside.attacks.worldmodel.train"], family
        parsed = dataclasses.asdict(parse_dataclass(Args, words[3:]))
        recorded = {k: v for k, v in entry["args"].items() if k != "out"}  # older entries lack later fields
        assert {k: parsed[k] for k in recorded} == recorded, family


def test_command_of_names_every_flag_away_from_its_default():
    from roadside.attacks.worldmodel.train import Args, command_of

    assert command_of(Args(family="highway", victim="highway-ppo-bc", out="x/y.pt")) == (
        "python -m roadside.attacks.worldmodel.train --family highway --victim highway-ppo-bc")
    assert command_of(Args(family="highway", victim="highway-ppo-bc", rollouts=500, vae_epochs=12)).endswith(
        "--victim highway-ppo-bc --rollouts 500 --vae-epochs 12")
