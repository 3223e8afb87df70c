"""Seeded, per-vehicle random streams for the stochastic plant effects.

Every stochastic effect (motor speed noise, Dryden turbulence, sensor noise) draws its
standard normal variates from its own stream, one per vehicle:

    stream of (vehicle with seed s, effect e) = numpy PCG64(SeedSequence([s, e]))

so that

* a vehicle's draws depend only on its own seed and the effect, never on the batch it flies
  in: a batch of N vehicles equals N separate runs bit for bit;
* switching one effect on or off does not change the realization of another (the streams
  are independent by construction of ``SeedSequence``);
* vehicles that share a seed share their realizations (common random numbers: two
  controllers in one batch can be flown through the same gusts).

Draws are made in chunks of :data:`CHUNK` control steps per vehicle (numpy's generators
fill arrays sequentially, so the sequence does not depend on N or on where a run stops).
"""

from __future__ import annotations

import numpy as np

__all__ = ["CHUNK", "STREAM_MOTOR", "STREAM_SENSING", "STREAM_WIND", "NoiseStream", "vehicle_generator"]

#: Control steps drawn per vehicle at a time.
CHUNK = 256

#: Stream identifiers (second entropy word of the SeedSequence).
STREAM_MOTOR = 1
STREAM_WIND = 2
STREAM_SENSING = 3


def vehicle_generator(seed: int, stream: int) -> np.random.Generator:
    """The generator of one vehicle's ``stream`` (PCG64 seeded by ``SeedSequence([seed, stream])``)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(stream)])))


class NoiseStream:
    """Standard normal variates, ``dim`` per control step, for the enabled vehicles of a batch.

    Parameters
    ----------
    seeds : array of int, shape (N,)
        Each vehicle's seed (>= 0).
    stream : int
        Which effect draws (:data:`STREAM_MOTOR`, ...).
    dim : int
        Variates per vehicle and step.
    enabled : array of bool, shape (N,)
        Vehicles that use the stream; the others get zeros and no generator.
    """

    def __init__(self, seeds: np.ndarray, stream: int, dim: int, enabled: np.ndarray) -> None:
        self.enabled = np.flatnonzero(enabled)
        self.dim = int(dim)
        self._n = len(seeds)
        self._gens = [vehicle_generator(int(seeds[i]), stream) for i in self.enabled]
        self._buf = np.zeros((CHUNK, self._n, self.dim))
        self._pos = CHUNK

    def next(self) -> np.ndarray:
        """The next step's variates, shape (N, dim) (zeros for vehicles not enabled)."""
        if self._pos == CHUNK:
            for j, i in enumerate(self.enabled):
                self._buf[:, i, :] = self._gens[j].standard_normal((CHUNK, self.dim))
            self._pos = 0
        out = self._buf[self._pos]
        self._pos += 1
        return out
