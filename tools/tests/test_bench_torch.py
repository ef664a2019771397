"""The best-mode PyTorch baseline computes what the reference computes (a fast baseline that
answered something else would not be a baseline)."""

import numpy as np
import torch

from partdex_ref.config import SCHEDULE
from partdex_ref.diffusion import Schedule
from partdex_ref.model import ball_query, fps
from partdex_tools.bench_torch import FastEncoder, FastEps, ball_query_topk, fps_fast


def test_topk_ball_query_equals_the_reference():
    g = np.random.default_rng(3)
    xyz = (g.random((2, 300, 3)) * 0.1).astype(np.float32)
    centres = xyz[:, :40]
    for r, ns in [(0.01, 8), (0.03, 16), (0.2, 32), (1e-4, 4), (1.0, 400)]:  # 400 > 300 points
        want = ball_query(xyz, centres, r, ns)
        for chunk in (7, 64):  # chunks that do and do not divide the 40 centres
            got = ball_query_topk(torch.from_numpy(xyz), torch.from_numpy(centres), r, ns, chunk).numpy()
            assert (got == want).all(), (r, ns, chunk)


def test_fast_fps_equals_the_reference():
    g = np.random.default_rng(4)
    xyz = (g.random((3, 500, 3)) * 0.1).astype(np.float32)
    xyz[1, 7] = xyz[1, 3]  # a tie
    assert (fps_fast(xyz, 100) == fps(xyz, 100)).all()


def test_fast_encoder_equals_the_reference_batched(tiny):
    cfg = tiny.cfg
    xyz = torch.from_numpy((np.random.default_rng(5).random((3, cfg["n_points"], 3)) * 0.1).astype(np.float32))
    with torch.inference_mode():
        fast = FastEncoder(tiny.obj_encoder)(xyz, cfg["sa_radius"])
        for b in range(3):  # the batch of three equals three separate reference calls
            want = tiny.encode_object(xyz[b:b + 1])[0]
            assert torch.allclose(fast[b], want, rtol=1e-4, atol=1e-5)


def test_fast_eps_equals_the_reference(tiny):
    cfg = tiny.cfg
    sched = Schedule.from_dict(SCHEDULE)
    g = torch.Generator().manual_seed(2)
    m = 2 * cfg["sa_npoint"][-1] + cfg["text_len"]
    ctx = torch.randn(3, m, cfg["context_dim"], generator=g)
    mask = torch.ones(3, m, dtype=torch.bool)
    mask[1, -2:] = False
    x = torch.randn(3, 61, generator=g)
    t = torch.tensor([0, 17, sched.T - 1])
    with torch.inference_mode():
        step = FastEps(tiny.eps_model, sched.T)
        step.cache(ctx, mask)
        fast = step(x, t)
        want = tiny.eps_model(x, t, ctx, mask)
    assert torch.allclose(fast, want, rtol=1e-4, atol=1e-5)
