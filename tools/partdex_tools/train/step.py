"""One training step's model side: the index-cached encoders, the batch loss, the frozen-encoder
phase, the EMA, the optimiser and the start-up check that the shortcuts equal the reference."""

from __future__ import annotations

import dataclasses
import time

import torch
import torch.nn.functional as F

from partdex_ref.diffusion import training_loss

from .data import Cloud


def stack_clouds(clouds):
    """Clouds [Cloud] -> (xyz [B, n_points, 3], [(fps [B, npoint], group [B, npoint, nsample])]
    per SA layer, as int64)."""
    xyz = torch.stack([c.xyz for c in clouds])
    layers = []
    for k in range(len(clouds[0].layers)):
        layers.append((torch.stack([c.layers[k].fps for c in clouds]).long(),
                       torch.stack([c.layers[k].group for c in clouds]).long()))
    return xyz, layers


def encode(encoder, xyz, layers):
    """The reference encoder's forward with precomputed indices: the same function (checked
    against it at start-up), computed channels-last, where CPU BatchNorm is several times faster."""
    feats = None
    rows = torch.arange(xyz.shape[0])[:, None]
    for sa, (fidx, gidx) in zip(encoder.sa, layers):
        new_xyz = xyz[rows, fidx]
        r3 = rows[:, :, None]
        grouped = xyz[r3, gidx] - new_xyz[:, :, None, :]
        if feats is not None:
            grouped = torch.cat([grouped, feats[r3, gidx]], dim=-1)
        b, m, ns, c = grouped.shape
        h = grouped.reshape(b * m * ns, c)
        for layer in sa.mlp:  # ConvBN as linear + BatchNorm over rows: the same function, channels last
            bn = layer.bn
            h = F.linear(h, layer.conv.weight[:, :, 0, 0])
            h = F.relu(F.batch_norm(h, bn.running_mean, bn.running_var, bn.weight, bn.bias,
                                    bn.training, bn.momentum, bn.eps))
            if bn.training:
                bn.num_batches_tracked.add_(1)
        feats = h.reshape(b, m, ns, -1).max(dim=2).values
        xyz = new_xyz
    return feats


def part_encoder(model):
    return model.obj_encoder if model.part_encoder is None else model.part_encoder


def geometry(model, rows):
    """The object and part tokens of a batch's draws [B/group, 16, C]: the cached features once
    the encoders are frozen, else the encoders run on the draws' clouds."""
    if rows[0].obj.features is not None:
        return (torch.stack([r.obj.features for r in rows]),
                torch.stack([r.part.features for r in rows]))
    oxyz, olayers = stack_clouds([r.obj for r in rows])
    pxyz, players = stack_clouds([r.part for r in rows])
    return encode(model.obj_encoder, oxyz, olayers), encode(part_encoder(model), pxyz, players)


def batch_loss(model, schedule, rows, gen_t):
    """The training loss of a batch of draws [Draw]: the context is computed once per draw and the
    denoiser's cross-attention shares it across the draw's grasps (``context_group``)."""
    group = rows[0].grasps.shape[0]
    g = torch.cat([r.grasps for r in rows])
    obj_geo, part_geo = geometry(model, rows)
    f_cat = torch.stack([r.cat_text.feats for r in rows])
    cat_valid = torch.stack([r.cat_text.valid for r in rows])
    f_part = torch.stack([r.part_text.feats for r in rows])
    part_valid = torch.stack([r.part_text.valid for r in rows])
    ctx, mask, _ = model.condition(obj_geo, part_geo, f_cat, f_part, cat_valid, part_valid)
    return training_loss(model.eps_model, schedule, model.normalizer.normalize(g), ctx, mask, gen_t,
                         context_group=group)


def ema_update(ema, model, decay: float) -> None:
    """EMA of the parameters; the buffers (BatchNorm statistics, normaliser) are copied."""
    with torch.no_grad():
        for pe, pm in zip(ema.parameters(), model.parameters()):
            pe.mul_(decay).add_(pm.detach(), alpha=1 - decay)
        for be, bm in zip(ema.buffers(), model.buffers()):
            be.copy_(bm)


def freeze_encoders(model, ema, objects, log) -> None:
    """A later phase of a run: the point encoders stop training. The model takes the EMA's
    encoders (weights and BatchNorm statistics, so training and the exported EMA see the same
    features), both are frozen in eval mode, and every cloud's 16 tokens are computed once and
    cached in it (``Cloud.features``): a step then runs only the text path and the denoiser,
    about 3× faster than a step that trains the encoders."""
    encoders = ["obj_encoder"] + (["part_encoder"] if model.part_encoder is not None else [])
    for name in encoders:
        getattr(model, name).load_state_dict(getattr(ema, name).state_dict())
        for m in (model, ema):
            getattr(m, name).eval().requires_grad_(False)
    t0 = time.time()

    def cached(encoder, clouds):
        xyz, layers = stack_clouds(clouds)
        feats = encode(encoder, xyz, layers)
        return [dataclasses.replace(c, features=f) for c, f in zip(clouds, feats)]

    with torch.no_grad():
        for o in objects:
            o.object_clouds = cached(model.obj_encoder, o.object_clouds)
            for label in o.part_clouds:
                o.part_clouds[label] = cached(part_encoder(model), o.part_clouds[label])
            for v in o.views or []:
                (v.object_cloud,) = cached(model.obj_encoder, [v.object_cloud])
                for label in v.part_clouds:
                    (v.part_clouds[label],) = cached(part_encoder(model), [v.part_clouds[label]])
    log(f"encoders frozen; features of {len(objects)} objects' clouds cached ({time.time() - t0:.0f} s)")


def text_params(model):
    """The text path (category–part cross-attention and its projection), for ``--text-lr``."""
    return list(model.text_xattn.parameters()) + list(model.cond_proj.parameters())


def make_optimizer(model, lr: float, text_lr=None):
    """Adam over two groups: the text path at ``text_lr`` (default ``lr``), everything else at ``lr``."""
    text = {id(p) for p in text_params(model)}
    rest = [p for p in model.parameters() if id(p) not in text]
    return torch.optim.Adam([{"params": rest, "lr": lr},
                             {"params": text_params(model), "lr": lr if text_lr is None else text_lr}])


def load_optimizer(opt, model, state, lr: float) -> None:
    """Restore Adam's moments from a checkpoint, also one saved with a single parameter group
    (runs before ``--text-lr``): moments are matched per parameter; the learning rates stay those
    ``opt`` was made with (the command line's)."""
    if len(state["param_groups"]) == 1:
        old = torch.optim.Adam(model.parameters(), lr=lr)
        old.load_state_dict(state)
        for p, st in old.state.items():
            opt.state[p] = st
    else:
        lrs = [g["lr"] for g in opt.param_groups]
        opt.load_state_dict(state)
        for g, lr_g in zip(opt.param_groups, lrs):
            g["lr"] = lr_g


def self_check(model, cloud: Cloud, cfg) -> None:
    """The shortcuts equal the reference (eval mode; raises if not): the index-cached encoder
    on ``cloud``, and the denoiser with a shared context (``context_group``) on random inputs."""
    model.eval()
    xyz, layers = stack_clouds([cloud])
    with torch.no_grad():
        a = encode(model.obj_encoder, xyz, layers)
        b = model.encode_object(xyz)
    err = (a - b).abs().max().item()
    if err > 1e-5:
        raise RuntimeError(f"cached-index encoder differs from the reference by {err}")
    gen = torch.Generator().manual_seed(0)
    m_tok = 32 + cfg["text_len"]
    ctx = torch.randn(2, m_tok, cfg["context_dim"], generator=gen)
    mask = torch.ones(2, m_tok, dtype=torch.bool)
    mask[:, 40:] = False
    x = torch.randn(8, cfg["d_x"], generator=gen)
    t = torch.tensor([0, 5, 17, 33, 50, 71, 90, 99])
    with torch.no_grad():
        ref = model.eps_model(x, t, ctx.repeat_interleave(4, dim=0), mask.repeat_interleave(4, dim=0))
        got = model.eps_model(x, t, ctx, mask, context_group=4)
    model.train()
    err = (ref - got).abs().max().item()
    if err > 1e-5:
        raise RuntimeError(f"grouped attn2 differs from the reference by {err}")
