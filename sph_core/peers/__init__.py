"""Peers: the SPH codes a user would pick instead, run on our scenes and judged by our
metrics.

A peer is not a :class:`~sph_core.sim.drivers.Driver`: it runs a whole simulation in its
own process (its Python bindings cannot be stepped from outside), times itself with its
own per-step timers and exports particle states, which are read back into our
:class:`~sph_core.sim.drivers.State` arrays.  ``run_peer`` returns a :class:`PeerRun`.

A peer either runs our scene (SPlisHSPlasH: our geometry, its model) or its own case of
one of our scenes, judged by the same instruments (PySPH: its own SPHERIC Test 2,
:mod:`sph_core.peers.pysph_peer`); ``Peer.scenes`` names the scenes a peer runs.

Peers are optional (``pip install -e ".[peers]"``); without one, ``availability``
says why and nothing crashes.
"""

from __future__ import annotations

from dataclasses import dataclass

from sph_core.peers import pysph_peer, splishsplash
from sph_core.peers.splishsplash import PeerRun, PeerUnavailable
from sph_core.sim.scene import Scene

__all__ = ["PEERS", "PeerRun", "PeerUnavailable", "availability", "peer", "run_peer"]


@dataclass(frozen=True)
class Peer:
    module: object
    method: str
    description: str
    worker: str  # the module its child process runs (part of its records' fingerprint)
    scenes: tuple = ()  # the scenes it runs (empty: every one); its own case where ``own_case``
    own_case: bool = False  # runs its own geometry and model of the scene, sampled by our probes

    def runs(self, scene: str) -> bool:
        return not self.scenes or scene in self.scenes


PEERS: dict[str, Peer] = {
    "splishsplash-wcsph": Peer(
        splishsplash,
        "wcsph",
        "SPlisHSPlasH (C++/OpenMP): weakly compressible SPH, Becker & Teschner 2007",
        "sph_core.peers._splishsplash_worker",
    ),
    "splishsplash-dfsph": Peer(
        splishsplash,
        "dfsph",
        "SPlisHSPlasH (C++/OpenMP): divergence-free SPH, Bender & Koschier 2017",
        "sph_core.peers._splishsplash_worker",
    ),
    "pysph-wcsph": Peer(
        pysph_peer,
        "wcsph",
        "PySPH (Cython/OpenMP): its own SPHERIC Test 2 (pysph.examples.dam_break_3d), WCSPH, Ramachandran et al. 2021",
        "sph_core.peers._pysph_worker",
        scenes=pysph_peer.SCENES,
        own_case=True,
    ),
}


def _peer(name: str) -> Peer:
    if name not in PEERS:
        raise ValueError(f"unknown peer {name!r}; choose from {', '.join(PEERS)}")
    return PEERS[name]


def availability(name: str) -> tuple[bool, str]:
    """(available, reason) for peer ``name`` on this machine."""
    return _peer(name).module.availability()


def peer(name: str) -> Peer:
    """The peer ``name``; ``ValueError`` for an unknown one."""
    return _peer(name)


def run_peer(name: str, scene: Scene, **options) -> PeerRun:
    """Run peer ``name`` on ``scene`` (options: :func:`splishsplash.run`, or
    :func:`pysph_peer.run` for its own case of the scene).

    ``ValueError`` for an unknown name or bad option, :class:`PeerUnavailable` when the
    peer cannot run here.
    """
    peer = _peer(name)
    return peer.module.run(scene, peer.method, peer_name=name, **options)
