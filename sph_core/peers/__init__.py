"""Peers: the SPH codes a user would pick instead, run on our scenes and judged by our
metrics.

A peer is not a :class:`~sph_core.sim.drivers.Driver`: it runs a whole simulation in its
own process (its Python bindings cannot be stepped from outside), times itself with its
own per-step timers and exports particle states, which are read back into our
:class:`~sph_core.sim.drivers.State` arrays.  ``run_peer`` returns a :class:`PeerRun`.

Peers are optional (``pip install -e ".[peers]"``); without one, ``availability``
says why and nothing crashes.
"""

from __future__ import annotations

from dataclasses import dataclass

from sph_core.peers import splishsplash
from sph_core.peers.splishsplash import PeerRun, PeerUnavailable
from sph_core.sim.scene import Scene

__all__ = ["PEERS", "PeerRun", "PeerUnavailable", "availability", "run_peer"]


@dataclass(frozen=True)
class Peer:
    module: object
    method: str
    description: str


PEERS: dict[str, Peer] = {
    "splishsplash-wcsph": Peer(
        splishsplash, "wcsph", "SPlisHSPlasH (C++/OpenMP): weakly compressible SPH, Becker & Teschner 2007"
    ),
    "splishsplash-dfsph": Peer(
        splishsplash, "dfsph", "SPlisHSPlasH (C++/OpenMP): divergence-free SPH, Bender & Koschier 2017"
    ),
}


def _peer(name: str) -> Peer:
    if name not in PEERS:
        raise ValueError(f"unknown peer {name!r}; choose from {', '.join(PEERS)}")
    return PEERS[name]


def availability(name: str) -> tuple[bool, str]:
    """(available, reason) for peer ``name`` on this machine."""
    return _peer(name).module.availability()


def run_peer(name: str, scene: Scene, **options) -> PeerRun:
    """Run peer ``name`` on ``scene`` (options: :func:`splishsplash.run`).

    ``ValueError`` for an unknown name or bad option, :class:`PeerUnavailable` when the
    peer cannot run here.
    """
    peer = _peer(name)
    return peer.module.run(scene, peer.method, peer_name=name, **options)
