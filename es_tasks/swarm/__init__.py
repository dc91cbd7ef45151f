"""Swarm tasks: the collective foraging arena of the paper (``swarm/Foraging``)."""
