"""The RLlib engine (Ray RLlib, new API stack; the ``distributed`` extra).

* :mod:`.env` - :class:`~.env.AUVCoordMultiAgentEnv` (one world, RLlib's
  ``MultiAgentEnv``), :class:`~.env.FleetVectorMultiAgentEnv` (B worlds in one core) and
  :class:`~.env.FleetEnvRunner` (the env runner that steps them in one compiled call).
* :mod:`.module` - :class:`~.module.FleetPPOTorchModule`: PPO policy and (centralised) critic.
* :mod:`.config` - ``configs/rllib_ppo.yaml``: the hyperparameters, resolved and checked.
* :mod:`.training` - :func:`~.training.train_rllib` (``auv-coord train --engine rllib``).
* :mod:`.policy` - :class:`~.policy.RLlibPolicy`: a checkpoint as a ``LearnedPolicy``
  (``auv-coord benchmark --policies rllib:DIR``), loaded without a Ray cluster.

See ``docs/distributed.md``.  Nothing is imported here: ray and torch load with the
submodules.
"""
