"""The iterative (HMR-style) regressor of SMPL parameters.

Θ = [body pose (23 x 6D), global orientation (6D), betas, pelvis offset (3)],
refined as ``Θ_{i+1} = Θ_i + f([feature, Θ_i])`` from a mean pose Θ_0 (a
buffer: identity rotations, zero betas, zero offset unless set with
:meth:`IterativeRegressor.set_initial`). Rotations and the offset are in the
cuboid frame (+y up); no camera parameters are regressed.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from mvcap.errors import check_shape
from mvcap.rotations import rot6d_to_matrix

NUM_BODY_JOINTS = 23
_IDENTITY_6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # first two columns of I


@dataclass(frozen=True)
class ThetaLayout:
    """Slices of the flat parameter vector Θ (B, size)."""

    num_betas: int = 10

    @property
    def body_pose(self) -> slice:
        return slice(0, NUM_BODY_JOINTS * 6)

    @property
    def global_orient(self) -> slice:
        s = NUM_BODY_JOINTS * 6
        return slice(s, s + 6)

    @property
    def betas(self) -> slice:
        s = NUM_BODY_JOINTS * 6 + 6
        return slice(s, s + self.num_betas)

    @property
    def offset(self) -> slice:
        s = NUM_BODY_JOINTS * 6 + 6 + self.num_betas
        return slice(s, s + 3)

    @property
    def size(self) -> int:
        return NUM_BODY_JOINTS * 6 + 6 + self.num_betas + 3


@dataclass
class Theta:
    """Θ split into named parts (cuboid frame).

    body_pose: (B, 23, 3, 3) parent-relative rotations; body_pose_6d: (B, 23, 6).
    global_orient: (B, 3, 3) body -> cuboid frame; global_orient_6d: (B, 6).
    betas: (B, num_betas). offset: (B, 3) pelvis minus cuboid centre, metres, cuboid frame.
    """

    body_pose: torch.Tensor
    body_pose_6d: torch.Tensor
    global_orient: torch.Tensor
    global_orient_6d: torch.Tensor
    betas: torch.Tensor
    offset: torch.Tensor

    @classmethod
    def split(cls, theta: torch.Tensor, layout: ThetaLayout) -> "Theta":
        B = theta.shape[0]
        pose6 = theta[:, layout.body_pose].reshape(B, NUM_BODY_JOINTS, 6)
        go6 = theta[:, layout.global_orient]
        return cls(
            body_pose=rot6d_to_matrix(pose6),
            body_pose_6d=pose6,
            global_orient=rot6d_to_matrix(go6),
            global_orient_6d=go6,
            betas=theta[:, layout.betas],
            offset=theta[:, layout.offset],
        )


class IterativeRegressor(nn.Module):
    """f_reg: two fully connected layers, applied ``iterations`` times.

    Input (B, F) features; output the list of Θ (B, layout.size) after each
    iteration (the last is the estimate; losses may use all), and the expected
    error of each of the 24 SMPL joints, (B, 24) metres, read from the last
    iteration's hidden layer (softplus + 5 mm, so it is never 0).
    """

    def __init__(
        self, in_features: int, hidden: int = 1024, iterations: int = 3, dropout: float = 0.1, num_betas: int = 10
    ):
        super().__init__()
        self.layout = ThetaLayout(num_betas)
        n = self.layout.size
        self.iterations = int(iterations)
        self.fc1 = nn.Linear(in_features + n, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.out = nn.Linear(hidden, n)
        self.sigma = nn.Linear(hidden, NUM_BODY_JOINTS + 1)
        self.drop = nn.Dropout(dropout)
        self.relu = nn.ReLU(inplace=True)
        nn.init.xavier_uniform_(self.out.weight, gain=0.01)
        nn.init.zeros_(self.out.bias)
        init = torch.zeros(n)
        init[self.layout.body_pose] = torch.tensor(_IDENTITY_6D).repeat(NUM_BODY_JOINTS)
        init[self.layout.global_orient] = torch.tensor(_IDENTITY_6D)
        self.register_buffer("theta_init", init)

    def set_initial(self, body_pose_6d: torch.Tensor | None = None, betas: torch.Tensor | None = None) -> None:
        """Start from another mean pose: body_pose_6d (23, 6), betas (num_betas,)."""
        with torch.no_grad():
            if body_pose_6d is not None:
                check_shape("body_pose_6d", body_pose_6d, (NUM_BODY_JOINTS, 6))
                self.theta_init[self.layout.body_pose] = body_pose_6d.reshape(-1).to(self.theta_init)
            if betas is not None:
                check_shape("betas", betas, (self.layout.num_betas,))
                self.theta_init[self.layout.betas] = betas.to(self.theta_init)

    def forward(self, features: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        theta = self.theta_init.expand(features.shape[0], -1)
        out = []
        for _ in range(self.iterations):
            h = self.drop(self.relu(self.fc1(torch.cat([features, theta], 1))))
            h = self.drop(self.relu(self.fc2(h)))
            theta = theta + self.out(h)
            out.append(theta)
        return out, nn.functional.softplus(self.sigma(h.detach()) - 3.0) + 0.005  # detached: the pose is not bent to it
