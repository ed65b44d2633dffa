"""What in C's input tells its teacher's action? `ptm diagnose c-teacher`.

C first imitates the local oracle C (`ptm.learn.imitation`), which plans on the occupancy within
`oracle.c_sense_m` of itself. This probe asks which inputs predict that teacher's action at all. It
collects teacher-labelled states as DAgger's second round does (the trained C and the teacher share the
wheel, half each) on the training houses and, held out, on the validation houses. One classifier
(scikit-learn's `HistGradientBoostingClassifier`, seeded) is fitted on the training states per input and
scored by its agreement with the teacher on the held-out states:
- `hint`: delta p alone (all a blind follower knows);
- `hint_free_distances`: delta p and the ray-cast free distances at C's current directions
  (`networks.encoder_depth_bins` bearings across each direction's view, log metres capped at
  `networks.encoder_depth_max_m`: the encoder's depth labels), the occupancy the teacher plans on as a
  camera could see it;
- `hint_read_distances`: delta p and those free distances as a ridge regression reads them from the
  current directions' frozen embeddings (one reader shared by the directions, fitted on the training
  states).
Beside them: `c`, the trained C's own agreement (its most likely action) on the same held-out states;
`majority`, the share of the commonest action there; and the reader's R^2 on both sets of states.
The gap from `hint_free_distances` to `hint_read_distances` is what the embeddings lose of where C can
drive; the gap from `hint_read_distances` to `c` is what C leaves unused of what they hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from pytorch_lightning.utilities import AttributeDict
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import Ridge

from ptm.config import Params
from ptm.errors import InputError
from ptm.learn.control_env import LocalControlEnv, control_houses
from ptm.learn.imitation import collect_round
from ptm.learn.modules import PairModule
from ptm.learn.store import load_weights, weights_path
from ptm.learn.train_control import view_depths
from ptm.learn.views import CachedViews
from ptm.sim.house import split_houses

TRAINING_ROUNDS = 4  # training states: this many imitation rounds' steps (`training.c.imitation.steps`)
HELD_OUT_ROUNDS = 3  # held-out states: this many validation rounds' steps (`training.c.imitation.validation_steps`)
TEACHER_SHARE = 0.5  # the teacher drives half the steps, C the rest (DAgger's second round)
ENVS = 16
READER_ROWS = 200_000  # direction rows the ridge reader is fitted on, at most
INPUTS = {"hint": ("hint",), "hint_free_distances": ("hint", "free"), "hint_read_distances": ("hint", "read")}


@dataclass
class TeacherStates:
    """Teacher-labelled states: what C was given, what the teacher did, and what C would do."""

    hint: np.ndarray  # (N, 3) delta p as C reads it
    free: np.ndarray  # (N, directions * depth_bins) ray-cast log free distances at C's current directions
    embeddings: np.ndarray  # (N, directions, D) the current directions' frozen embeddings
    labels: np.ndarray  # (N,) the teacher's action
    c_actions: np.ndarray  # (N,) C's most likely action


def teacher_states(
    params: Params, data_dir: Path, split: str, policy: PairModule, steps: int, seed: int
) -> TeacherStates:
    """`steps` states on `split`'s houses, C and the teacher sharing the wheel, labelled by the teacher."""
    _, houses = control_houses(params, data_dir, split, with_truths=True)
    try:
        envs = [LocalControlEnv(params, houses, True, seed=seed * 1000 + index) for index in range(ENVS)]
        samples = collect_round(policy, envs, steps, TEACHER_SHARE, seed)
        depths = view_depths(params, houses)
        directions = cast(AttributeDict, policy.hparams).views
        views = CachedViews([house.table for house in houses]).gather(samples.requests)
        with torch.no_grad():
            c_actions = policy(views, torch.from_numpy(samples.extra))[:, :3].argmax(1).numpy()
        free = depths.gather(samples.requests[:, :directions]).numpy()
    finally:
        for house in houses:
            house.scene.close()
    return TeacherStates(
        samples.extra, free.reshape(len(free), -1), views[:, :directions].numpy(), samples.labels, c_actions
    )


def agreement(train_x: np.ndarray, train_y: np.ndarray, held_x: np.ndarray, held_y: np.ndarray, seed: int) -> float:
    """The share of held-out labels a classifier fitted on the training rows predicts."""
    model = HistGradientBoostingClassifier(random_state=seed).fit(train_x, train_y)
    return float((model.predict(held_x) == held_y).mean())


def fit_reader(embeddings: np.ndarray, free: np.ndarray, seed: int) -> Ridge:
    """A ridge regression from one direction's embedding (D,) to its free distances, on up to `READER_ROWS` rows."""
    x, y = embeddings.reshape(-1, embeddings.shape[-1]), free.reshape(-1, free.shape[1] // embeddings.shape[1])
    rows = np.random.default_rng(seed).permutation(len(x))[:READER_ROWS]
    return Ridge(alpha=1.0).fit(x[rows], y[rows])


def read_distances(reader: Ridge, embeddings: np.ndarray) -> np.ndarray:
    """(N, directions * depth_bins) free distances the reader reads from (N, directions, D) embeddings."""
    return reader.predict(embeddings.reshape(-1, embeddings.shape[-1])).reshape(len(embeddings), -1)


def r_squared(predicted: np.ndarray, actual: np.ndarray) -> float:
    """1 - residual variance / variance, over every value."""
    return float(1.0 - np.var(predicted - actual) / np.var(actual))


def teacher_diagnosis(params: Params, data_dir: Path) -> dict[str, Any]:
    """Held-out agreement with the teacher per input, beside C's own and the majority action's (see the module)."""
    data_dir = Path(data_dir)
    if not split_houses(data_dir, "val"):
        raise InputError(f"{data_dir}: c-teacher holds its states out on the validation houses, and there are none")
    training = params.training
    policy = load_weights(weights_path(data_dir, "c"), "c", PairModule).eval()
    train = teacher_states(params, data_dir, "train", policy, TRAINING_ROUNDS * training.c.imitation.steps, params.seed)
    held = teacher_states(
        params, data_dir, "val", policy, HELD_OUT_ROUNDS * training.c.imitation.validation_steps, params.seed + 1
    )
    reader = fit_reader(train.embeddings, train.free, params.seed)
    columns = {
        name: {"hint": states.hint, "free": states.free, "read": read_distances(reader, states.embeddings)}
        for name, states in (("train", train), ("held_out", held))
    }
    result: dict[str, Any] = {
        "states": {"train": len(train.labels), "held_out": len(held.labels)},
        "teacher_share": TEACHER_SHARE,
        "reader_r2": {
            name: r_squared(columns[name]["read"], states.free)
            for name, states in (("train", train), ("held_out", held))
        },
        "majority": float(np.bincount(held.labels, minlength=3).max() / len(held.labels)),
        "c": float((held.c_actions == held.labels).mean()),
    }
    for name, parts in INPUTS.items():
        train_x, held_x = (np.hstack([columns[split][part] for part in parts]) for split in ("train", "held_out"))
        result[name] = agreement(train_x, train.labels, held_x, held.labels, params.seed)
    return result
