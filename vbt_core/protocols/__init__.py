"""Collection protocols: VBT and the paper's baselines (success, coverage, play)."""

from vbt_core.protocols.base import Guide, Protocol
from vbt_core.protocols.coverage import CoverageProtocol
from vbt_core.protocols.events import KINDS, KeyEvent
from vbt_core.protocols.play import PlayProtocol
from vbt_core.protocols.success_demo import SuccessProtocol
from vbt_core.protocols.vbt import VBTProtocol

PROTOCOLS: dict[str, type[Protocol]] = {
    p.name: p for p in (VBTProtocol, SuccessProtocol, CoverageProtocol, PlayProtocol)
}


def make_protocol(name: str) -> Protocol:
    if name not in PROTOCOLS:
        raise ValueError(f"protocol: expected one of {sorted(PROTOCOLS)}, got {name!r}")
    return PROTOCOLS[name]()


__all__ = ["Guide", "KINDS", "KeyEvent", "PROTOCOLS", "Protocol", "make_protocol"]
