"""Random keys. Everything random in learn/ draws from "rbg" keys: with this XLA's CPU
compiler, ten threefry draws in one jitted function took 10 s to compile, rbg 1.6 s.
Agents carry the raw key data (a plain uint32 array) so that checkpoints hold an array.
"""

from __future__ import annotations

import jax

IMPL = "rbg"


def new_key(seed: int) -> jax.Array:
    return jax.random.key(seed, impl=IMPL)


def unpack(data: jax.Array) -> jax.Array:
    return jax.random.wrap_key_data(data, impl=IMPL)


def pack(key: jax.Array) -> jax.Array:
    return jax.random.key_data(key)
