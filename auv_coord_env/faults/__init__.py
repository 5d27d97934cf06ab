"""Fault models for coordinated depth control (pure numpy).

:mod:`.network` models imperfect communication (fixed and jittered delay,
Bernoulli and Gilbert-Elliott loss, a limited message rate, switching topologies
and Markov link failures) and produces the same :class:`~auv_coord_env.comms.Inbox`
as the ideal ``SlotTable.deliver``.  Other fault models live in their own
submodules of this package and are imported from there.
"""

from .network import GilbertElliott, LinkFaults, Network, TopologySchedule

__all__ = ["GilbertElliott", "LinkFaults", "Network", "TopologySchedule"]
