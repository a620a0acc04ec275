"""A cyclic numpy replay buffer of whole episodes, missions stored as instruction ids.

Episodes are written in one piece when they end (the original mission and
every teacher relabelling, Algorithm 1), so consecutive slots hold
consecutive frames of one episode: :meth:`ReplayBuffer.sample` draws
independent transitions (KGW), :meth:`ReplayBuffer.sample_sequences` draws
runs of consecutive frames with episode-start flags (the recurrent ViZDoom
net, appendix E).
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np


#: The per-transition arrays besides the observations (one value per slot).
PER_TRANSITION = ("action", "reward", "terminated", "mission", "start")


class ReplayBuffer:
    """``capacity`` transitions ``(obs, action, reward, next_obs, terminated, mission id)``.

    ``obs_shapes`` maps observation keys (e.g. ``"image"``, ``"history"``) to
    ``(shape, dtype)``; ``obs`` and, with ``store_next`` (independent
    transitions), ``next_obs`` are stored per key. Sequences need no
    ``next_obs``: the next observation is the next slot's (a recurrent loss
    reads it there), which halves the memory and the writes of Doom frames.
    The oldest transitions are overwritten once full (cyclic, as in the paper).
    """

    def __init__(self, capacity: int, obs_shapes: dict[str, tuple[tuple[int, ...], Any]], store_next: bool = True) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"capacity={capacity!r}; it must be a positive int")
        self.capacity = int(capacity)
        self.store_next = bool(store_next)
        self.obs = {k: np.zeros((capacity, *s), dtype=d) for k, (s, d) in obs_shapes.items()}
        self.next_obs = {k: np.zeros((capacity, *s), dtype=d) for k, (s, d) in obs_shapes.items()} if store_next else {}
        self.action = np.zeros(capacity, dtype=np.int64)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        self.mission = np.zeros(capacity, dtype=np.int64)
        self.start = np.zeros(capacity, dtype=bool)  # first step of an episode
        self.pos = 0
        self.size = 0
        self.added = 0  # transitions ever written

    def __len__(self) -> int:
        return self.size

    def add_episode(
        self,
        obs: dict[str, np.ndarray],
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        mission: int,
    ) -> None:
        """Write one episode: ``obs[k]`` holds ``T + 1`` observations, the rest ``T`` entries."""
        steps = len(actions)
        if steps == 0:
            return
        if steps > self.capacity:
            raise ValueError(f"an episode of {steps} steps does not fit a buffer of {self.capacity}")
        idx = (self.pos + np.arange(steps)) % self.capacity
        for k in self.obs:
            self.obs[k][idx] = obs[k][:-1]
        for k in self.next_obs:
            self.next_obs[k][idx] = obs[k][1:]
        self.action[idx] = actions
        self.reward[idx] = rewards
        self.terminated[idx] = terminated
        self.mission[idx] = mission
        self.start[idx] = False
        self.start[idx[0]] = True
        self.pos = int((self.pos + steps) % self.capacity)
        self.size = min(self.size + steps, self.capacity)
        self.added += steps

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, Any]:
        """``batch`` transitions drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch)
        return self._gather(idx)

    def sample_sequences(self, batch: int, length: int, rng: np.random.Generator) -> dict[str, Any]:
        """``batch`` runs of ``length`` consecutive slots, fields shaped ``(length, batch, ...)``.

        Each run starts at the first step of a random stored episode (as
        appendix E samples "the start of a random episode") and may continue
        into the episodes written after it; ``start`` marks where the
        recurrent state must be reset. Runs never cross the write position.
        """
        if self.size < length:
            raise ValueError(f"the buffer holds {self.size} transitions, fewer than a sequence of {length}")
        # valid first slots: episode starts whose run of `length` stays behind the write head
        oldest = self.pos if self.size == self.capacity else 0
        offset = (np.arange(self.size) + oldest) % self.capacity  # slot of the i-th oldest transition
        age_ok = np.arange(self.size) <= self.size - length
        candidates = offset[age_ok & self.start[offset]]
        if len(candidates) == 0:
            candidates = offset[age_ok]
        first = rng.choice(candidates, size=batch)
        idx = (first[None, :] + np.arange(length)[:, None]) % self.capacity
        out = self._gather(idx)
        out["start"] = self.start[idx].copy()
        out["start"][0] = True
        return out

    def _gather(self, idx: np.ndarray) -> dict[str, Any]:
        if not self.store_next and idx.ndim == 1:
            raise ValueError("this buffer stores no next observations (store_next=False): sample sequences from it")
        return {
            "obs": {k: v[idx] for k, v in self.obs.items()},
            **({"next_obs": {k: v[idx] for k, v in self.next_obs.items()}} if self.store_next else {}),
            "action": self.action[idx],
            "reward": self.reward[idx],
            "terminated": self.terminated[idx],
            "mission": self.mission[idx],
        }

    # ------------------------------------------------------------ checkpoint
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to restore the buffer: the filled part of each array, zlib-packed (:func:`pack`).

        Observations repeat a lot (a KGW buffer of 100k transitions: 113 MB raw, 4 MB packed, 0.8 s at
        level 1, measured); :meth:`load_state_dict` also takes the plain arrays of older checkpoints.
        """
        n = self.size
        return {
            "capacity": self.capacity,
            "obs": {k: pack(v[:n]) for k, v in self.obs.items()},
            "next_obs": {k: pack(v[:n]) for k, v in self.next_obs.items()},
            **{name: pack(getattr(self, name)[:n]) for name in PER_TRANSITION},
            "pos": self.pos,
            "size": self.size,
            "added": self.added,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(f"checkpoint buffer capacity {state['capacity']} != configured {self.capacity}")
        n = state["size"]
        if self.store_next and n and not state["next_obs"]:
            raise ValueError("the checkpoint's buffer stores no next observations, but this buffer needs them (store_next=True)")
        for k in self.obs:
            self.obs[k][:n] = unpack(state["obs"][k])
        for k in self.next_obs:
            self.next_obs[k][:n] = unpack(state["next_obs"][k])
        for name in PER_TRANSITION:
            getattr(self, name)[:n] = unpack(state[name])
        self.pos, self.size, self.added = int(state["pos"]), int(n), int(state["added"])


def pack(array: np.ndarray) -> dict[str, Any]:
    """An array as ``{"zlib": bytes, "dtype": str, "shape": list}`` (plain types: checkpoints load with ``weights_only``)."""
    array = np.ascontiguousarray(array)
    return {"zlib": zlib.compress(array.tobytes(), 1), "dtype": array.dtype.str, "shape": list(array.shape)}


def unpack(packed: dict[str, Any] | np.ndarray) -> np.ndarray:
    """The array :func:`pack` packed (a plain array, from an older checkpoint, is returned as it is)."""
    if isinstance(packed, np.ndarray):
        return packed
    if not isinstance(packed, dict) or set(packed) != {"zlib", "dtype", "shape"}:
        raise ValueError(f"a packed buffer array has keys zlib, dtype and shape; got {type(packed).__name__}")
    data, dtype, shape = packed["zlib"], np.dtype(packed["dtype"]), tuple(int(v) for v in packed["shape"])
    if dtype.kind not in "biuf" or any(n < 0 for n in shape) or not isinstance(data, bytes):
        raise ValueError(f"a packed buffer array must be zlib bytes of a plain numeric dtype and shape; "
                         f"got {type(data).__name__}, {dtype}, {shape}")
    expected = dtype.itemsize * int(np.prod(shape))
    # deflate cannot pack more than ~1032:1, so a larger claim is refused before anything is inflated;
    # inflating stops at the claimed size, so a stream that holds more never fills memory either
    if expected > 1032 * len(data) + 64:
        raise ValueError(f"a packed buffer array claims {expected} bytes of {dtype} {shape} from {len(data)} packed bytes, "
                         "more than zlib can pack")
    inflate = zlib.decompressobj()
    raw = inflate.decompress(data, expected)
    if len(raw) != expected or inflate.unconsumed_tail or not inflate.eof:
        raise ValueError(f"a packed buffer array holds {'more' if inflate.unconsumed_tail else len(raw)} bytes, "
                         f"not the {expected} of {dtype} {shape}")
    return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()


def unpacked(state: dict[str, Any]) -> dict[str, Any]:
    """A buffer's :meth:`ReplayBuffer.state_dict` with every array unpacked (to read a checkpoint's buffer)."""
    out = dict(state)
    for part in ("obs", "next_obs"):
        out[part] = {k: unpack(v) for k, v in state[part].items()}
    for name in PER_TRANSITION:
        out[name] = unpack(state[name])
    return out
