"""The paper's networks (section 4.1): a 5-layer CNN view encoder and the pair heads of C, L and R.

A panorama enters as its `network_views` 120-degree views; each is encoded to `embedding` features and
the head takes the concatenated embeddings of both panoramas (C adds the pose hint). Localization over
N vertices needs one encoder pass, not N: the head's first layer splits, W [e_cur; e_v] = W1 e_cur +
W2 e_v, so W2 e_v is computed once per vertex (`FactorizedReachability`).
"""

from __future__ import annotations

import torch
from torch import nn


class ViewEncoder(nn.Module):
    """Five convolutions (stride 2) and a linear layer: (B, 3, S, S) uint8-range images -> (B, embedding)."""

    def __init__(self, embedding: int = 1024, width: int = 32) -> None:
        super().__init__()
        channels = [3, width, width * 2, width * 4, width * 4, width * 8]
        layers: list[nn.Module] = []
        for c_in, c_out in zip(channels, channels[1:]):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)]
        self.convs = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(2)
        self.project = nn.Linear(channels[-1] * 4, embedding)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Embeddings of a batch of views."""
        features = self.pool(self.convs(images.float() / 255.0))
        return self.project(features.flatten(1))


class PairHead(nn.Module):
    """Four fully connected layers with batch norm over [views of A; views of B (; extra)] -> `outputs`."""

    def __init__(self, views: int, embedding: int, outputs: int, extra: int = 0, hidden: int = 512) -> None:
        super().__init__()
        self.views, self.embedding = views, embedding
        self.first = nn.Linear(2 * views * embedding + extra, hidden)
        self.rest = nn.Sequential(
            nn.BatchNorm1d(hidden), nn.ReLU(inplace=True),
            nn.Linear(hidden, hidden), nn.BatchNorm1d(hidden), nn.ReLU(inplace=True),
            nn.Linear(hidden, hidden), nn.BatchNorm1d(hidden), nn.ReLU(inplace=True),
            nn.Linear(hidden, outputs),
        )

    def forward(self, a: torch.Tensor, b: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """Logits for pairs: a and b are (B, views * embedding)."""
        parts = [a, b] + ([extra] if extra is not None else [])
        return self.rest(self.first(torch.cat(parts, dim=1)))

    def split_first(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The first layer's weight halves acting on A and on B."""
        width = self.views * self.embedding
        return self.first.weight[:, :width], self.first.weight[:, width : 2 * width]


class ReachabilityNet(nn.Module):
    """L(O_1, O_2): encoder + pair head with one logit."""

    def __init__(self, views: int = 4, embedding: int = 1024, width: int = 32, hidden: int = 512) -> None:
        super().__init__()
        self.views = views
        self.encoder = ViewEncoder(embedding, width)
        self.head = PairHead(views, embedding, 1, hidden=hidden)

    def embed(self, views: torch.Tensor) -> torch.Tensor:
        """(B, views, 3, S, S) -> (B, views * embedding)."""
        batch = views.shape[0]
        return self.encoder(views.flatten(0, 1)).reshape(batch, -1)

    def forward(self, a_views: torch.Tensor, b_views: torch.Tensor) -> torch.Tensor:
        """Probabilities for pairs of panoramas given as their views."""
        return torch.sigmoid(self.head(self.embed(a_views), self.embed(b_views))).squeeze(1)


class FactorizedReachability:
    """L of one observation against N fixed vertices with a single encoder pass per query."""

    def __init__(self, net: ReachabilityNet, vertex_views: torch.Tensor, batch: int = 256) -> None:
        self.net = net.eval()
        with torch.no_grad():
            embeddings = torch.cat([net.embed(vertex_views[i : i + batch]) for i in range(0, len(vertex_views), batch)])
            _, w_vertex = net.head.split_first()
            self.vertex_part = embeddings @ w_vertex.T  # (N, hidden): W2 e_v, once
            self.vertex_embeddings = embeddings

    def scores(self, query_views: torch.Tensor) -> torch.Tensor:
        """L(query, v) for every vertex: query_views is (views, 3, S, S)."""
        with torch.no_grad():
            w_query, _ = self.net.head.split_first()
            query_part = self.net.embed(query_views.unsqueeze(0)) @ w_query.T + self.net.head.first.bias
            return torch.sigmoid(self.net.head.rest(self.vertex_part + query_part)).squeeze(1)
