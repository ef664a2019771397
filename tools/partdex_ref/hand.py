"""MANO-format hand model: linear blend skinning, batched (docs/MODEL.md, "Hand model").

Arrays (numpy or torch, float64 recommended for the reference):
v_template [V,3], shapedirs [V,3,10], posedirs [V,3,135], J_regressor [16,V], weights [V,16],
parents [16] (root −1), tip_vertex_ids [5] (thumb, index, middle, ring, pinky).
"""

from __future__ import annotations

import torch

REORDER_21 = [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]
PARENTS = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]
SMALL_ANGLE = 1e-6  # below this |r| (rad) Rodrigues uses the series I + K + K²/2


def rodrigues(r: torch.Tensor) -> torch.Tensor:
    """Axis-angle r [..., 3] -> rotation matrices [..., 3, 3] (exact; series for tiny angles)."""
    phi = r.norm(dim=-1, keepdim=True)  # [..., 1]
    z = torch.zeros_like(r[..., 0])
    K = torch.stack([z, -r[..., 2], r[..., 1], r[..., 2], z, -r[..., 0], -r[..., 1], r[..., 0], z],
                    dim=-1).reshape(r.shape[:-1] + (3, 3))  # [r]x, unnormalised
    eye = torch.eye(3, dtype=r.dtype).expand(K.shape)
    K2 = K @ K
    small = (phi[..., 0] < SMALL_ANGLE)[..., None, None]
    safe = torch.where(phi < SMALL_ANGLE, torch.ones_like(phi), phi)[..., None]
    exact = eye + torch.sin(safe) / safe * K + (1 - torch.cos(safe)) / (safe * safe) * K2
    series = eye + K + 0.5 * K2
    return torch.where(small, series, exact)


class HandModel:
    """Batched MANO-format forward pass on torch tensors."""

    def __init__(self, arrays: dict, dtype=torch.float64):
        t = lambda k: torch.as_tensor(arrays[k], dtype=dtype)  # noqa: E731
        self.v_template, self.shapedirs, self.posedirs = t("v_template"), t("shapedirs"), t("posedirs")
        self.J_regressor, self.weights = t("J_regressor"), t("weights")
        self.parents = [int(p) for p in arrays["parents"]]
        self.tips = torch.as_tensor(arrays["tip_vertex_ids"], dtype=torch.long)
        self.faces = torch.as_tensor(arrays["faces"], dtype=torch.long)
        self.dtype = dtype

    def forward(self, g: torch.Tensor):
        """Denormalised grasps g [B, 61] -> (vertices [B, V, 3], joints21 [B, 21, 3]) in metres."""
        g = g.to(self.dtype)
        b = g.shape[0]
        theta, beta, tau = g[:, :48].reshape(b, 16, 3), g[:, 48:58], g[:, 58:61]
        v_s = self.v_template + torch.einsum("vcl,bl->bvc", self.shapedirs, beta)
        J = torch.einsum("jv,bvc->bjc", self.J_regressor, v_s)  # [B, 16, 3]
        R = rodrigues(theta)  # [B, 16, 3, 3]
        eye = torch.eye(3, dtype=self.dtype)
        f = (R[:, 1:] - eye).reshape(b, 135)
        v_p = v_s + torch.einsum("vck,bk->bvc", self.posedirs, f)
        G = [None] * 16
        for j in range(16):
            p = self.parents[j]
            Lj = torch.zeros(b, 4, 4, dtype=self.dtype)
            Lj[:, :3, :3] = R[:, j]
            Lj[:, :3, 3] = J[:, j] if p < 0 else J[:, j] - J[:, p]
            Lj[:, 3, 3] = 1
            G[j] = Lj if p < 0 else G[p] @ Lj
        G = torch.stack(G, dim=1)  # [B, 16, 4, 4]
        Rg, Jp = G[:, :, :3, :3], G[:, :, :3, 3]
        A = torch.zeros_like(G)
        A[:, :, :3, :3] = Rg
        A[:, :, :3, 3] = Jp - (Rg @ J[..., None])[..., 0]
        A[:, :, 3, 3] = 1
        T = torch.einsum("vj,bjxy->bvxy", self.weights, A)
        verts = (T[:, :, :3, :3] @ v_p[..., None])[..., 0] + T[:, :, :3, 3]
        verts = verts + tau[:, None]
        joints16 = Jp + tau[:, None]
        joints21 = torch.cat([joints16, verts[:, self.tips]], dim=1)[:, REORDER_21]
        return verts, joints21

    def surface_points(self, verts: torch.Tensor) -> torch.Tensor:
        """Vertices followed by every face centroid: [B, V + F, 3] (docs/MODEL.md, "Consistency and
        selection")."""
        tri = verts[:, self.faces]  # [B, F, 3, 3]
        cent = (tri[:, :, 0] + tri[:, :, 1] + tri[:, :, 2]) / 3
        return torch.cat([verts, cent], dim=1)
