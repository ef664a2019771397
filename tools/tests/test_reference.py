"""Tests of the PyTorch reference: shapes, exact single-token facts, schedule, masks, determinism."""

import math

import numpy as np
import pytest
import torch

from partdex_ref import rng
from partdex_ref.config import REGISTRY, get_config, param_count, tensor_specs
from partdex_ref.diffusion import Schedule, antithetic_t, apply_step, plan, sample, timestep, training_loss
from partdex_ref.model import PartDexTOG, ball_query, fps, pad_tokens, timestep_embedding
from partdex_ref.synth import fnv1a64, synthesize


def test_module_tree_equals_tensor_list():
    for name in REGISTRY:
        cfg = get_config(name)
        sd = {k: tuple(v.shape) for k, v in PartDexTOG(cfg).state_dict().items()
              if not k.endswith("num_batches_tracked")}
        specs = {s.name: s.shape for s in tensor_specs(cfg)}
        assert sd == specs, name


def test_paper_parameter_count():
    assert param_count(get_config("paper")) == 23_775_357


def test_shapes(tiny):
    cfg = tiny.cfg
    xyz = torch.rand(2, cfg["n_points"], 3) * 0.1
    outs = tiny.encode_object(xyz, return_all=True)
    for (x, f), npnt, w in zip(outs, cfg["sa_npoint"], cfg["sa_mlps"]):
        assert x.shape == (2, npnt, 3) and f.shape == (2, npnt, w[-1])
    L, td = cfg["text_len"], cfg["text_dim"]
    geo = outs[-1][1]
    valid = torch.ones(2, L, dtype=torch.bool)
    ctx, mask, fcp = tiny.condition(geo, geo, torch.randn(2, L, td), torch.randn(2, L, td), valid, valid)
    assert fcp.shape == (2, L, cfg["xattn_dim"])
    assert ctx.shape == (2, 2 * cfg["sa_npoint"][-1] + L, cfg["context_dim"]) and mask.shape == ctx.shape[:2]
    eps = tiny.eps_model(torch.randn(2, 61), torch.tensor([5, 99]), ctx, mask)
    assert eps.shape == (2, 61)


def test_attn1_single_token_equals_to_out_to_v(tiny):
    blk = tiny.eps_model.layers[1].transformer_blocks[0]
    x = torch.randn(3, 1, tiny.cfg["heads"] * tiny.cfg["dim_head"])
    with torch.no_grad():
        full = blk.attn1(x)
        short = blk.attn1.to_out(blk.attn1.to_v(x))
    assert torch.allclose(full, short, atol=1e-6)


def test_schedule_values():
    s = Schedule()
    assert abs(s.alphas_cumprod_64[99] - 0.60248) < 1e-5
    assert s.betas_64[0] == 1e-4 and abs(s.betas_64[99] - 1e-2) < 1e-17
    assert float(s.coef1[0]) == 1.0 and float(s.coef2[0]) == 0.0
    assert math.log(float(s.sigma_64[0]) ** 2) == pytest.approx(-46.0517, abs=1e-4)  # ln max(β̃_0, 1e-20)
    assert np.all(np.diff(s.alphas_cumprod_64) < 0)
    assert float(s.sigma[0]) == pytest.approx(1e-10, rel=1e-6)


def test_timestep_embedding_cosines_first():
    e = timestep_embedding(torch.tensor([5]), 512)[0]
    assert e[0] == pytest.approx(math.cos(5.0), abs=1e-6)
    assert e[256] == pytest.approx(math.sin(5.0), abs=1e-6)
    assert e[255] == pytest.approx(1.0, abs=1e-6)


def test_text_mask_ignores_padding(tiny):
    cfg = tiny.cfg
    L, td = cfg["text_len"], cfg["text_dim"]
    g = torch.Generator().manual_seed(0)
    cat, valid_c = pad_tokens(torch.randn(5, td, generator=g).numpy(), L)
    part, valid_p = pad_tokens(torch.randn(3, td, generator=g).numpy(), L)
    part2 = part.copy()
    part2[3:] = 7.0  # garbage in padded rows must not matter
    a = tiny.text_xattn(torch.from_numpy(cat)[None], torch.from_numpy(part)[None], torch.from_numpy(valid_p)[None])
    b = tiny.text_xattn(torch.from_numpy(cat)[None], torch.from_numpy(part2)[None], torch.from_numpy(valid_p)[None])
    assert torch.equal(a, b)
    geo = torch.randn(1, 2 * cfg["sa_npoint"][-1] // 2, cfg["context_dim"])
    ctx, mask, _ = tiny.condition(geo, geo, torch.from_numpy(cat)[None], torch.from_numpy(part)[None],
                                  torch.from_numpy(valid_c)[None], torch.from_numpy(valid_p)[None])
    assert mask[0, : 2 * geo.shape[1]].all() and mask[0, 2 * geo.shape[1]:].sum() == 5
    ctx2 = ctx.clone()
    ctx2[0, 2 * geo.shape[1] + 5:] = 100.0  # padded category rows are masked as keys
    x, t = torch.randn(1, 61), torch.tensor([50])
    assert torch.allclose(tiny.eps_model(x, t, ctx, mask), tiny.eps_model(x, t, ctx2, mask), atol=1e-6)


def test_truncation():
    f, v = pad_tokens(np.ones((30, 4), dtype=np.float32), 16)
    assert f.shape == (16, 4) and v.all()


def test_sampler_is_deterministic(tiny):
    cfg = tiny.cfg
    ctx = torch.randn(2, 2 * cfg["sa_npoint"][-1] + cfg["text_len"], cfg["context_dim"])
    mask = torch.ones(ctx.shape[:2], dtype=torch.bool)
    noise = torch.from_numpy(np.stack([rng.candidate_noise(3, 0, k, 100, 61) for k in range(2)]))
    a = sample(tiny.eps_model, Schedule(), ctx, mask, noise)
    b = sample(tiny.eps_model, Schedule(), ctx, mask, noise)
    assert torch.equal(a, b) and torch.isfinite(a).all()


def test_full_ddpm_plan_is_the_schedules_sampler():
    sch = Schedule()
    steps = plan(sch)
    assert [st["t"] for st in steps] == list(range(99, -1, -1))
    g = torch.Generator().manual_seed(3)
    x1 = torch.randn(4, 61, generator=g)
    x2 = x1.clone()
    for st in steps:
        eps, z = torch.randn(4, 61, generator=g), torch.randn(4, 61, generator=g)
        x1 = sch.step(x1, eps, st["t"], z if st["t"] > 0 else None)
        x2 = apply_step(st, x2, eps, z if st["draws"] else None)
        assert torch.equal(x1, x2), st["t"]


def test_few_step_plans():
    sch = Schedule()
    assert [timestep(i, 5, 100) for i in range(5)] == [0, 25, 50, 74, 99]
    assert [st["t"] for st in plan(sch, 1)] == [99]
    for s in (1, 5, 10, 50):
        ts = [st["t"] for st in plan(sch, s, "ddim")]
        assert ts[0] == 99 and ts[-1] == (0 if s > 1 else 99) and ts == sorted(ts, reverse=True)
        assert len(set(ts)) == s
    # DDIM (eta 0) with the true noise recovers x0 exactly, in any number of steps
    x0, eps = torch.tensor([0.25, -0.5, 1.0]), torch.tensor([0.7, -1.1, 0.2])
    for s in (1, 5, 10, 50):
        ab = sch.alphas_cumprod_64[99]
        x = (math.sqrt(ab) * x0.double() + math.sqrt(1 - ab) * eps.double()).float()
        for st in plan(sch, s, "ddim"):
            x = apply_step(st, x, eps, torch.zeros(3) if st["draws"] else None)
        assert torch.allclose(x, x0, atol=1e-5), s
    for bad in [dict(steps=101), dict(steps=10, sampler="ddpm", eta=0.5),
                dict(steps=10, sampler="ddim", eta=1.5), dict(steps=10, sampler="euler")]:
        with pytest.raises(ValueError):
            plan(sch, **bad)


def test_training_loss_and_antithetic_t(tiny):
    t = antithetic_t(7, 100, torch.Generator().manual_seed(1))
    assert len(t) == 7 and all(int(t[i]) + int(t[4 + i]) == 99 for i in range(3))
    cfg = tiny.cfg
    ctx = torch.randn(4, 2 * cfg["sa_npoint"][-1] + cfg["text_len"], cfg["context_dim"])
    mask = torch.ones(ctx.shape[:2], dtype=torch.bool)
    loss = training_loss(tiny.eps_model, Schedule(), torch.randn(4, 61), ctx, mask, torch.Generator().manual_seed(2))
    assert loss.ndim == 0 and loss.item() > 0


def test_fps_and_ball_query_semantics():
    xyz = np.array([[[0, 0, 0], [1, 0, 0], [0.1, 0, 0], [1, 0, 0], [0.5, 0, 0]]], dtype=np.float32)
    idx = fps(xyz, 3)[0]
    assert list(idx) == [0, 1, 4]  # start 0, farthest, ties → first index (3 equals 1)
    bq = ball_query(xyz, xyz[:, [2]], 0.1, 4)[0, 0]
    assert list(bq) == [2, 2, 2, 2]  # 0 lies at exactly r (strict <); only itself, repeated
    bq = ball_query(xyz, xyz[:, [4]], 0.6, 3)[0, 0]
    assert list(bq) == [0, 1, 2]  # first by index, not nearest


def test_rng_reference_values():
    assert rng.mix64(0) == 0xE220A8397B1DCDAF
    g = rng.Xoshiro256pp(0)
    assert [g.next_u64() for _ in range(2)] != [0, 0]
    a = rng.candidate_noise(5, 1, 2, 100, 61)
    b = rng.candidate_noise(5, 1, 2, 100, 61)
    c = rng.candidate_noise(5, 1, 3, 100, 61)
    assert a.shape == (100, 61) and np.array_equal(a, b) and not np.array_equal(a, c)
    assert abs(float(a.mean())) < 0.1 and abs(float(a.std()) - 1) < 0.05


def test_resample():
    s = rng.stream_seed(9, rng.TAG_RESAMPLE_OBJECT)
    i = rng.resample_indices(s, 100, 40)
    assert len(set(i.tolist())) == 40 and i.max() < 100
    j = rng.resample_indices(s, 10, 25)
    assert list(j[:10]) == list(range(10)) and j.max() < 10


def test_synth_is_counter_based():
    cfg = get_config("tiny")
    a, b = synthesize(cfg, 1), synthesize(cfg, 1)
    c = synthesize(cfg, 2)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["cond_proj.weight"], c["cond_proj.weight"])
    w = a["eps_model.time_embed.2.weight"]
    bound = 1 / math.sqrt(w.shape[1])
    assert np.abs(w).max() <= bound and np.abs(w).max() > 0.95 * bound
    assert fnv1a64("") == 0xCBF29CE484222325
    assert np.all(a["obj_encoder.sa.0.mlp.0.bn.running_var"] == 1)
