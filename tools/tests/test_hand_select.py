"""Hand forward pass and selection in the reference."""

import numpy as np
import torch

from partdex_ref.hand import HandModel, rodrigues
from partdex_ref.select import consistency, min_distances, select


def _hand():
    from partdex_tools import make_fixtures
    return make_fixtures.test_hand()


def test_rodrigues_exact_and_series():
    r = torch.tensor([[0.0, 0.0, np.pi / 2], [1e-9, 0, 0], [0.3, -0.2, 0.5]], dtype=torch.float64)
    R = rodrigues(r)
    assert torch.allclose(R[0], torch.tensor([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64), atol=1e-12)
    for m in R:
        assert torch.allclose(m @ m.T, torch.eye(3, dtype=torch.float64), atol=1e-12)


def test_zero_pose_gives_template_and_regressed_joints():
    arr = _hand()
    h = HandModel(arr)
    v, j = h.forward(torch.zeros(1, 61, dtype=torch.float64))
    assert torch.allclose(v[0], torch.as_tensor(arr["v_template"]), atol=1e-12)
    j16 = arr["J_regressor"] @ arr["v_template"]
    assert np.allclose(j[0, 0].numpy(), j16[0]) and np.allclose(j[0, 5].numpy(), j16[1])


def test_translation_and_root_rotation_about_wrist():
    arr = _hand()
    h = HandModel(arr)
    g = torch.zeros(2, 61, dtype=torch.float64)
    g[1, :3] = torch.tensor([0.4, -0.3, 0.2])
    g[:, 58:] = torch.tensor([0.1, -0.2, 0.3])
    v, j = h.forward(g)
    wrist = torch.as_tensor(arr["J_regressor"][0] @ arr["v_template"]) + g[0, 58:]
    assert torch.allclose(j[0, 0], wrist) and torch.allclose(j[1, 0], wrist)  # root about J_0
    # bone lengths do not depend on the pose
    gp = g.clone()
    gp[1, 3:48] = 0.3
    _, jp = h.forward(gp)
    assert torch.allclose((j[1, 1] - j[1, 0]).norm(), (jp[1, 1] - jp[1, 0]).norm())


def test_consistency_and_selection():
    surface = torch.tensor([[0.0, 0, 0], [1.0, 0, 0]], dtype=torch.float64)
    pts = np.array([[0.001, 0, 0], [0.5, 0, 0], [1.004, 0, 0], [2, 0, 0]])
    d = min_distances(pts, surface)
    assert np.allclose(d, [0.001, 0.5, 0.004, 1.0])
    assert consistency(d, 0.005) == 0.5
    assert consistency(d, 0.004) == 0.25  # strict <
    assert select([0.1, 0.5, 0.5, 0.2]) == 1
