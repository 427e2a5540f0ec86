"""Collection protocols: VBT and the paper's baselines (success, coverage, play), and the
evaluation protocol a policy's rollouts follow; `runner.py` is the one episode loop."""

from vbt_core.protocols.base import Guide, Protocol
from vbt_core.protocols.coverage import CoverageProtocol
from vbt_core.protocols.evaluation import EvaluationProtocol
from vbt_core.protocols.events import KINDS, KeyEvent
from vbt_core.protocols.play import PlayProtocol
from vbt_core.protocols.success_demo import SuccessProtocol
from vbt_core.protocols.vbt import VBTProtocol

# What an operator (a person or a scripted one) can be asked to follow.
COLLECTION_PROTOCOLS: dict[str, type[Protocol]] = {
    p.name: p for p in (VBTProtocol, SuccessProtocol, CoverageProtocol, PlayProtocol)
}
EVALUATION_PROTOCOL = EvaluationProtocol.name
PROTOCOLS: dict[str, type[Protocol]] = {**COLLECTION_PROTOCOLS, EVALUATION_PROTOCOL: EvaluationProtocol}


def make_protocol(name: str) -> Protocol:
    if name not in PROTOCOLS:
        raise ValueError(f"protocol: expected one of {sorted(PROTOCOLS)}, got {name!r}")
    return PROTOCOLS[name]()


__all__ = ["COLLECTION_PROTOCOLS", "EVALUATION_PROTOCOL", "Guide", "KINDS", "KeyEvent", "PROTOCOLS",
           "Protocol", "make_protocol"]
